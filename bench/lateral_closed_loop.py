"""Closed-loop results of the lateral MPC (paper 2) against the pure-Python plant, as tables.

The plant is the one the tests use (``tests/lateral_plant.py``: the BicycleLateral FMU's
equations by RK4 at 1 ms, the StepperActuator's rules at 10 ms, recommended stepper per
parameter set), so the numbers here are those the tests assert bounds on. Tables:

1. lane changes and obstacles: final and largest tracking error ``|Y - Y_ref|`` [m], smallest
   distance of the body to the road edges [m] (< 0: off the road), largest ``|psi|`` [rad] and
   ``|delta|`` [rad], smallest plant clearance to the obstacle [m], largest slack [m], fallbacks,
   OSQP iterations (median / max), and the time the controller gave up (InfeasibleQPError);
2. steady lateral offset under a constant disturbance with the front stiffness 30 % low;
3. spectral radius of the linearised loop (unconstrained MPC + estimator + plant) vs speed.

Usage::

    python bench/lateral_closed_loop.py
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "support"))

from lateral_plant import closed_loop, closed_loop_spectral_radius, lateral_extent, with_stiffness

from controllers.lateral.bicycle_model import PARAMETER_SETS

SMALL = {"parameter_set": "small_car"}
CAR = {"parameter_set": "passenger_car"}
OBST = {"parameter_set": "passenger_car", "scenario": "obstacle", "lanes": 3, "start_lane": 1}
SMALL_OBST = {"parameter_set": "small_car", "scenario": "obstacle", "lanes": 3, "start_lane": 1}

RUNS = [
    ("small car, lane change, 1 m/s", SMALL, 1.0, 20.0),
    ("  fixed model", dict(SMALL, scheduling="fixed"), 1.0, 20.0),
    ("small car, lane change, 3 m/s", SMALL, 3.0, 10.0),
    ("  fixed model", dict(SMALL, scheduling="fixed"), 3.0, 10.0),
    ("small car, 4 m lane change, 3 m/s", dict(SMALL, lane_change_length=4.0), 3.0, 8.0),
    ("  fixed model", dict(SMALL, scheduling="fixed", lane_change_length=4.0), 3.0, 8.0),
    ("car, lane change, 10 m/s", CAR, 10.0, 15.0),
    ("  fixed model", dict(CAR, scheduling="fixed"), 10.0, 15.0),
    ("car, lane change, 20 m/s", CAR, 20.0, 10.0),
    ("  fixed model", dict(CAR, scheduling="fixed"), 20.0, 10.0),
    ("car, obstacle (MathWorks), 10 m/s", OBST, 10.0, 10.0),
    ("car, obstacle detected at 15 m, 10 m/s", dict(OBST, detection_distance=15.0), 10.0, 10.0),
    ("car, obstacle (MathWorks), 20 m/s", OBST, 20.0, 6.0),
    ("small car, obstacle, 1 m/s", SMALL_OBST, 1.0, 22.0),
    ("small car, obstacle, 3 m/s", SMALL_OBST, 3.0, 9.0),
]


def row(label, params, vx, duration):
    log, mpc = closed_loop(params, vx, duration)
    r, road = mpc.config.resolved, mpc.config.road
    half = lateral_extent(log["fine_psi"], r["car_length"], r["car_width"])
    margin = min((log["fine_Y"] - half - road.right_edge).min(), (road.left_edge - log["fine_Y"] - half).min())
    e = np.abs(log["Y"] - log["y_ref"])
    clearance = np.min(log["fine_clearance"])
    aborted = "-" if log["aborted_at"] is None else f"{log['aborted_at']:.1f} s"
    return (f"| {label} | {e[-1]:.4f} | {e.max():.3f} | {margin:.2f} | {np.abs(log['fine_psi']).max():.2f} | "
            f"{np.abs(log['delta_cmd']).max():.3f} | {'-' if math.isinf(clearance) else f'{clearance:.2f}'} | "
            f"{log['slack'].max():.2f} | {int(log['fallback'].sum())} | "
            f"{np.median(log['iterations']):.0f} / {log['iterations'].max():.0f} | {aborted} |")


def offset(name, vx, parameters, **disturbance):
    log, _ = closed_loop(dict(parameters, parameter_set=name, scenario="lane_keep"), vx, 30.0,
                         plant=with_stiffness(PARAMETER_SETS[name], 0.7), **disturbance)
    return float(np.mean(log["Y"][-20:]))


def main() -> None:
    print("| run | final err [m] | max err [m] | road margin [m] | max psi [rad] | max delta [rad] | "
          "clearance [m] | max slack [m] | fallbacks | iterations med / max | gave up at |")
    print("| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    for run in RUNS:
        print(row(*run))
    print()
    print("| parameter set, speed | disturbance | estimator (default) | no estimator | output disturbance only |")
    print("| --- | --- | ---: | ---: | ---: |")
    for name, vx in (("small_car", 1.0), ("passenger_car", 10.0)):
        force = PARAMETER_SETS[name].m * 9.81 * math.sin(math.radians(5.0))
        for label, disturbance in ((f"side force m g sin 5 deg = {force:.3g} N", {"F_side": force}),
                                   ("steering bias 0.01 rad", {"steering_bias": 0.01})):
            values = [offset(name, vx, p, **disturbance) for p in
                      ({}, {"estimator": "none"}, {"disturbance_model": "heading"})]
            print(f"| {name}, {vx:g} m/s | {label} | " + " | ".join(f"{v * 1e3:.2f} mm" for v in values) + " |")
    print()
    print("| parameter set | model | " + " | ".join(f"{v:g} m/s" for v in (1, 2, 3, 4, 6, 10, 20)) + " |")
    print("| --- | --- |" + " ---: |" * 7)
    for name in ("small_car", "passenger_car"):
        for scheduling in ("fixed", "scheduled"):
            radii = [closed_loop_spectral_radius({"parameter_set": name, "scheduling": scheduling}, v)
                     for v in (1, 2, 3, 4, 6, 10, 20)]
            label = "fixed at 1 m/s" if scheduling == "fixed" else "scheduled"
            print(f"| {name} | {label} | " + " | ".join(f"{x:.3f}" for x in radii) + " |")


if __name__ == "__main__":
    main()
