"""Simulations of the built FMUs in fmpy against independent references, and plant physics.

References are written here from the equations in docs/fmus.md (not from model.c) and integrated
with scipy's solve_ivp (DOP853, rtol = atol = 1e-12), interval by interval with the inputs held:

- Co-Simulation: fmpy sets each input at every communication point (linear interpolation of the
  table) and the FMU holds it over the step, so the inputs vary smoothly and the reference holds
  them on the same 10 ms grid.
- Model Exchange: fmpy's CVode runs without a stop time and may step past an output point with the
  old input, so a smoothly varying input cannot be reproduced exactly; the ME tests use inputs
  that change in steps at input events (repeated time points in the table), where fmpy stops,
  enters event mode and restarts CVode, so the reference is exact.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmu_driver import Plant
from plant_reference import (
    LAT,
    LONG,
    H,
    bicycle_rhs,
    held_input_reference,
    held_values,
    longitudinal_rhs,
    signals,
    simulate,
    step_signals,
    step_values,
)

CS_TOL = {"v": 1e-9, "x": 1e-8, "a": 1e-9, "y": 1e-9, "ydot": 1e-9, "psi": 1e-9, "psidot": 1e-9,
          "X": 1e-8, "Y": 1e-8}
ME_TOL = {name: 1e-6 for name in CS_TOL}

LONG_INPUTS = (("u", "theta", "s"), (lambda t: 0.5 + 1.5 * np.sin(0.4 * t),
                                     lambda t: 0.08 * np.sin(0.25 * t),
                                     lambda t: 0.6 * np.sin(0.7 * t)))
LAT_INPUTS = (("delta",), (lambda t: 0.03 * np.sin(1.3 * t) + 0.02 * np.sin(0.4 * t),))


def _check(result, reference, names, tolerances):
    for i, name in enumerate(names):
        error = np.max(np.abs(result[name][1:] - reference[:, i]))
        assert error < tolerances[name], f"{name}: max error {error:.3g} >= {tolerances[name]:.3g}"


@pytest.mark.parametrize("interface", ["CoSimulation", "ModelExchange"])
@pytest.mark.parametrize("suffix", ["", "-fmi3"])
def test_vehicle_longitudinal_matches_reference(built_fmus, suffix, interface):
    """20 s with time-varying u, theta, s (slip crossing zero) from v0 = 3 m/s; max abs error
    below CS_TOL (CS, RK4) or ME_TOL (ME, CVode rtol 1e-10) in v, x and a."""
    stop = 20.0
    cs = interface == "CoSimulation"
    table = (signals if cs else step_signals)(*LONG_INPUTS, stop)
    result = simulate(built_fmus["VehicleLongitudinal" + suffix], interface, table, stop, v0=3.0, x0=1.0)
    times = result["time"]
    assert np.allclose(times, np.arange(0, stop + H / 2, H), atol=1e-12)
    held = held_values(table, LONG_INPUTS[0], times) if cs else step_values(*LONG_INPUTS, times)
    ref = held_input_reference(longitudinal_rhs, [3.0, 1.0], times, held)
    # a at t[k+1] is dv/dt at the state reached there, with the inputs held over [t[k], t[k+1]] in
    # CS (fmpy records before it applies the next inputs) and the inputs after t[k+1] in ME (fmpy
    # records after the input event has been handled)
    after = [k if cs else min(k + 1, len(held) - 1) for k in range(len(ref))]
    accel = np.array([[longitudinal_rhs(0, x, *held[j])[0]] for x, j in zip(ref, after)])
    _check(result, ref, ("v", "x"), CS_TOL if cs else ME_TOL)
    _check(result, accel, ("a",), CS_TOL if cs else ME_TOL)
    assert np.ptp(result["v"]) > 5  # the run is not trivial


@pytest.mark.parametrize("interface", ["CoSimulation", "ModelExchange"])
@pytest.mark.parametrize("suffix", ["", "-fmi3"])
@pytest.mark.parametrize("vx", [3.0, 10.0])
def test_bicycle_lateral_matches_reference(built_fmus, suffix, interface, vx):
    """10 s of sinusoidal steering from a non-zero initial state; max abs error below CS_TOL /
    ME_TOL in all six states."""
    stop = 10.0
    cs = interface == "CoSimulation"
    table = (signals if cs else step_signals)(*LAT_INPUTS, stop)
    x0 = dict(y0=0.5, ydot0=0.1, psi0=0.2, psidot0=-0.05, X0=1.0, Y0=-2.0)
    result = simulate(built_fmus["BicycleLateral" + suffix], interface, table, stop, vx=vx, **x0)
    times = result["time"]
    assert np.allclose(times, np.arange(0, stop + H / 2, H), atol=1e-12)
    p = {**LAT, "vx": vx}
    held = held_values(table, ("delta",), times) if cs else step_values(*LAT_INPUTS, times)
    ref = held_input_reference(lambda t, y, d: bicycle_rhs(t, y, d, p), list(x0.values()), times, held)
    _check(result, ref, ("y", "ydot", "psi", "psidot", "X", "Y"), CS_TOL if cs else ME_TOL)
    assert np.ptp(result["psi"]) > 0.05


@pytest.mark.parametrize("plant,inputs", [("VehicleLongitudinal", LONG_INPUTS), ("BicycleLateral", LAT_INPUTS)])
@pytest.mark.parametrize("interface", ["CoSimulation", "ModelExchange"])
def test_fmi2_and_fmi3_agree(built_fmus, plant, inputs, interface):
    """Same core and equations: CS results agree to 1e-12, ME (CVode) to 1e-10."""
    table = (signals if interface == "CoSimulation" else step_signals)(*inputs, 10.0)
    a, b = (simulate(built_fmus[plant + s], interface, table, 10.0) for s in ("", "-fmi3"))
    tol = 1e-12 if interface == "CoSimulation" else 1e-10
    for name in a.dtype.names:
        assert np.max(np.abs(a[name] - b[name])) <= tol, name


def test_fmi2_and_fmi3_stepper_agree(built_fmus):
    table = signals(("delta_cmd",), (lambda t: 0.2 * np.sin(3 * t),), 2.0)
    a, b = (simulate(built_fmus["StepperActuator" + s], "CoSimulation", table, 2.0) for s in ("", "-fmi3"))
    assert np.array_equal(a["delta"], b["delta"])


# ---- physics --------------------------------------------------------------------------------------

@pytest.mark.parametrize("suffix", ["", "-fmi3"])
def test_car_at_rest_on_a_flat_road_stays_exactly_at_rest(built_fmus, suffix):
    """u = 0, theta = 0, any slip: v, x and a stay exactly 0 for 100 s (no creeping backwards)."""
    table = signals(("u", "theta", "s"), (np.zeros_like, np.zeros_like, lambda t: 0.5 + 0 * t), 100.0, dt=1.0)
    result = simulate_fmu(str(built_fmus["VehicleLongitudinal" + suffix]), stop_time=100.0, output_interval=0.1,
                          input=table)
    assert len(result) == 1001
    assert np.all(result["v"] == 0.0) and np.all(result["x"] == 0.0) and np.all(result["a"] == 0.0)


@pytest.mark.parametrize("suffix", ["", "-fmi3"])
def test_coast_down_deceleration(built_fmus, suffix):
    """At 30 m/s on a flat road with u = 0: a = -(drag + rolling)/m, and v decreases monotonically."""
    with Plant(built_fmus["VehicleLongitudinal" + suffix]) as plant:
        plant.initialize(v0=30.0, s=0.25)
        (a0,) = plant.get("a")
        p = LONG
        expected = -(0.5 * p["Cd"] * p["rho"] * p["Af"] * 30.0**2
                     + p["Cr"] * (1 + p["k_beta"] * 0.25) * p["m"] * p["g"] * math.tanh(300.0)) / p["m"]
        assert a0 == pytest.approx(expected, rel=1e-14)
        v = plant.run(0.0, 0.1, 300, ("v",))[:, 0]
    assert np.all(np.diff(v) < 0) and 0 < v[-1] < 30.0


def understeer_yaw_rate(vx, delta, p=LAT):
    """Steady-state yaw rate of the linear bicycle: vx delta / (L + K_us vx^2), with
    K_us = (m / L) (lr / (2 Cf) - lf / (2 Cr)) [rad s^2/m] (axle stiffness 2 Cf, 2 Cr)."""
    L = p["lf"] + p["lr"]
    K_us = p["m"] / L * (p["lr"] / (2 * p["Cf"]) - p["lf"] / (2 * p["Cr"]))
    return vx * delta / (L + K_us * vx**2)


@pytest.mark.parametrize("suffix", ["", "-fmi3"])
@pytest.mark.parametrize("vx", [5.0, 10.0, 25.0])
def test_bicycle_steady_state_yaw_rate(built_fmus, suffix, vx):
    """Constant delta = 0.02 rad for 40 s: psidot settles to the linear-theory value (rel 1e-9)."""
    with Plant(built_fmus["BicycleLateral" + suffix]) as plant:
        plant.initialize(vx=vx, delta=0.02)
        psidot = plant.run(0.0, 0.05, 800, ("psidot",))[:, 0]
    assert psidot[-1] == pytest.approx(understeer_yaw_rate(vx, 0.02), rel=1e-9)
    assert understeer_yaw_rate(vx, 0.02) < vx * 0.02 / (LAT["lf"] + LAT["lr"])  # the car understeers


# ---- stepper ----------------------------------------------------------------------------------------

def _lround(x):
    return math.floor(x + 0.5) if x >= 0 else -math.floor(-x + 0.5)


def stepper_reference(commands, h, q, rate, delta0=0.0):
    """The stepper rule of docs/fmus.md: move toward the nearest step of the command by at most
    floor(budget) steps, budget += rate h per step, carried while moving, reset when reached."""
    steps, budget, out = _lround(delta0 / q), 0.0, []
    for cmd in commands:
        error = _lround(cmd / q) - steps
        if error == 0:
            budget = 0.0
        else:
            total = budget + rate * h
            n = min(math.floor(total), abs(error))
            steps += n if error > 0 else -n
            budget = 0.0 if n == abs(error) else total - n
        out.append(steps * q)
    return np.array(out)


STEPPER = dict(step_angle=math.radians(1.8), gear_ratio=10.0, microsteps=8, max_step_rate=2000.0)
Q = STEPPER["step_angle"] / (STEPPER["gear_ratio"] * STEPPER["microsteps"])


def _stepper_run(path, commands, h, **params):
    with Plant(path) as plant:
        plant.initialize(**params)
        (q,) = plant.get("q")
        out = plant.run(0.0, h, len(commands), ("delta",), lambda t: {"delta_cmd": commands[round(t / h)]})[:, 0]
    return q, out


@pytest.mark.parametrize("suffix", ["", "-fmi3"])
@pytest.mark.parametrize("h", [0.01, 0.00125, 0.0173])
def test_stepper_is_quantised_rate_limited_and_reaches_the_command(built_fmus, suffix, h):
    """Every output is an integer multiple of q; per step it moves at most ceil(rate h) steps
    (exactly rate h q when rate h is an integer); over any window of n steps at most
    rate n h + 1 steps; it settles on the step nearest to the command; it equals the reference."""
    n = 400
    t = np.arange(n) * h
    commands = np.where(t < 0.5 * n * h, 0.35, -0.1234567) + 0.02 * np.sin(40 * t) * (t > 0.8 * n * h)
    commands[int(0.3 * n):int(0.35 * n)] = 0.2  # a reversal while moving
    q, delta = _stepper_run(built_fmus["StepperActuator" + suffix], commands, h)
    assert q == pytest.approx(Q, rel=1e-15)
    k = delta / q
    assert np.max(np.abs(k - np.round(k))) < 1e-6
    steps = np.round(k).astype(int)
    moves = np.abs(np.diff(np.concatenate([[0], steps])))
    rate_h = STEPPER["max_step_rate"] * h
    assert moves.max() <= math.ceil(rate_h - 1e-9)
    if rate_h == round(rate_h):
        assert np.all(np.abs(np.diff(delta)) <= rate_h * q + 1e-12)
    for window in (1, 7, 50):
        span = np.abs(steps[window:] - steps[:-window])
        assert span.max() <= rate_h * window + 1
    np.testing.assert_array_equal(delta, stepper_reference(commands, h, q, STEPPER["max_step_rate"]))


@pytest.mark.parametrize("suffix", ["", "-fmi3"])
def test_stepper_long_run_rate_is_exact(built_fmus, suffix):
    """rate h = 2.5 steps per communication step: after 1000 steps toward a far target the motor
    has moved exactly 2500 steps (the fractional budget is carried, never lost)."""
    h = 2.5 / STEPPER["max_step_rate"]
    q, delta = _stepper_run(built_fmus["StepperActuator" + suffix], np.full(1000, 10.0), h)
    assert round(delta[-1] / q) == 2500
    assert set(np.diff(np.round(delta / q)).astype(int)) == {2, 3}


@pytest.mark.parametrize("suffix", ["", "-fmi3"])
def test_stepper_settles_on_the_nearest_step(built_fmus, suffix):
    q, delta = _stepper_run(built_fmus["StepperActuator" + suffix], np.full(200, 0.1), 0.01, delta0=-0.05)
    assert delta[0] != pytest.approx(-0.05)
    assert delta[-1] == pytest.approx(_lround(0.1 / q) * q, abs=1e-15)
    assert abs(delta[-1] - 0.1) <= q / 2


@pytest.mark.parametrize("suffix", ["", "-fmi3"])
def test_stepper_misses_steps_only_when_overloaded(built_fmus, suffix):
    """With |tau_load| > tau_pullout the commanded steps are lost (the rotor stays put, the driver
    counts on); once the load drops, the motor moves again but keeps the lost offset."""
    with Plant(built_fmus["StepperActuator" + suffix]) as plant:
        plant.initialize(tau_pullout=0.3)
        def load(t):
            return {"delta_cmd": 0.2, "tau_load": 0.5 if 0.05 <= t < 0.15 else 0.1}
        delta = plant.run(0.0, 0.01, 100, ("delta",), load)[:, 0]
        lost = plant.get("lost_steps")[0]
        (q,) = plant.get("q")
    assert np.all(np.diff(delta[5:15]) == 0) and delta[4] > 0
    assert lost == 200  # 10 steps of 20 microsteps
    assert delta[-1] == pytest.approx((_lround(0.2 / q) - lost) * q, abs=1e-15)


@pytest.mark.parametrize("suffix", ["", "-fmi3"])
def test_stepper_lost_steps_stay_bounded_at_the_counter_limits(built_fmus, suffix):
    """Full-range moves alternating with and without overload: the rotor (steps - lost_steps) is
    clamped to +-1e9 like the counter, so lost_steps never overflows its int (it wrapped to
    -1294967296 before)."""
    with Plant(built_fmus["StepperActuator" + suffix]) as plant:
        plant.initialize(max_step_rate=1e12)
        (q,) = plant.get("q")
        rows = []
        for k in range(8):
            up = k % 2 == 0
            plant.set(delta_cmd=1e6 if up else -1e6, tau_load=1.0 if up else 0.0)
            plant.do_step(0.01 * k, 0.01)
            steps, lost = plant.get("steps", "lost_steps")
            rows.append((steps, lost, plant.get("delta")[0]))
    for steps, lost, delta in rows:
        assert abs(steps) == 10**9 and abs(lost) <= 2 * 10**9
        assert abs(steps - lost) <= 10**9 and delta == (steps - lost) * q
    # overloaded up: the rotor stays; free down: it follows to the -1e9 stop and stays there
    assert [r[:2] for r in rows[:3]] == [(10**9, 10**9), (-(10**9), 0), (10**9, 2 * 10**9)]
    assert {r[2] for r in rows[1:]} == {-(10**9) * q}
