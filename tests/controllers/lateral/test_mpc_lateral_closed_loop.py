"""Lane changes in closed loop against the Python bicycle + stepper; fixed vs scheduled model.

"No lane-boundary violation" means: at every communication step (10 ms) the car's body, the
``car_length x car_width`` rectangle centred on the centre of gravity and rotated by ``psi``,
lies between the road edges (so in particular its centre does). Its lateral half extent is
``(L/2)|sin psi| + (W/2)|cos psi|``.
"""

from __future__ import annotations

import numpy as np
import pytest
from lateral_plant import closed_loop, closed_loop_spectral_radius, lateral_extent

SMALL = {"parameter_set": "small_car"}
CAR = {"parameter_set": "passenger_car"}


def body_margins(log, mpc):
    """Smallest distance of the body to the right and to the left road edge [m] (< 0: off the road)."""
    r, road = mpc.config.resolved, mpc.config.road
    half = lateral_extent(log["fine_psi"], r["car_length"], r["car_width"])
    return (log["fine_Y"] - half - road.right_edge).min(), (road.left_edge - log["fine_Y"] - half).min()


def tracking(log):
    e = log["Y"] - log["y_ref"]
    return abs(e[-1]), np.abs(e).max()


@pytest.mark.parametrize("scheduling", ["scheduled", "fixed"])
def test_small_car_lane_change_at_1_mps(scheduling):
    log, mpc = closed_loop(dict(SMALL, scheduling=scheduling), 1.0, 20.0)
    final, worst = tracking(log)
    assert log["aborted_at"] is None and not log["fallback"].any()
    assert log["y_ref"][-1] == 1.0 and final < 0.05  # in the left lane, 1 m to the left
    assert final < 1e-3 and worst < 0.03
    right, left = body_margins(log, mpc)
    assert right > 0.3 and left > 0.3
    assert np.all(log["vx_model"] == 1.0)  # at vx_lin, both variants are the same controller


def test_scheduled_small_car_completes_the_lane_change_at_3_mps():
    log, mpc = closed_loop(SMALL, 3.0, 10.0)
    final, worst = tracking(log)
    assert log["aborted_at"] is None and not log["fallback"].any()
    assert final < 1e-3 and worst < 0.03
    assert min(body_margins(log, mpc)) > 0.3
    assert np.all(log["vx_model"] == 3.0)


def test_fixed_small_car_model_lags_badly_at_3_mps_but_its_linear_loop_is_stable():
    log, mpc = closed_loop(dict(SMALL, scheduling="fixed"), 3.0, 10.0)
    final, worst = tracking(log)
    assert np.all(log["vx_model"] == 1.0)
    assert worst > 0.3  # 30 % of the lane width off the reference (scheduled: < 3 cm)
    assert final < 0.05  # ... yet it completes: the estimator's disturbances absorb the model error
    assert min(body_margins(log, mpc)) > 0
    assert closed_loop_spectral_radius(dict(SMALL, scheduling="fixed"), 3.0) < 0.97


def test_fixed_small_car_model_leaves_the_road_on_a_sharper_lane_change_at_3_mps():
    sharp = {"lane_change_length": 4.0}
    fixed, mpc = closed_loop(dict(SMALL, scheduling="fixed", **sharp), 3.0, 8.0)
    assert min(body_margins(fixed, mpc)) < 0  # saturated steering, heading beyond 1 rad: off the road
    assert np.abs(fixed["fine_psi"]).max() > 1.0
    scheduled, mpc = closed_loop(dict(SMALL, **sharp), 3.0, 8.0)
    assert min(body_margins(scheduled, mpc)) > 0.3 and tracking(scheduled)[0] < 1e-3


@pytest.mark.parametrize("vx", [10.0, 20.0])
def test_passenger_car_lane_change_scheduled_completes_and_fixed_fails(vx):
    log, mpc = closed_loop(CAR, vx, 100.0 / vx + 5.0)
    final, worst = tracking(log)
    assert log["aborted_at"] is None and not log["fallback"].any()
    assert log["y_ref"][-1] == 4.0 and final < 1e-3 and worst < 0.03
    assert min(body_margins(log, mpc)) > 0.9
    fixed, mpc = closed_loop(dict(CAR, scheduling="fixed"), vx, 100.0 / vx + 5.0)
    # the model linearised at 1 m/s makes the loop unstable: the car leaves the road within
    # seconds, after which OSQP stops converging and the controller gives up
    assert min(body_margins(fixed, mpc)) < -1.0
    assert fixed["aborted_at"] is not None and fixed["aborted_at"] < 5.0


@pytest.mark.parametrize("parameters, vx, stable", [
    (dict(SMALL, scheduling="fixed"), 1.0, True), (dict(SMALL, scheduling="fixed"), 3.0, True),
    (dict(SMALL, scheduling="fixed"), 6.0, True), (dict(CAR, scheduling="fixed"), 3.0, True),
    (dict(CAR, scheduling="fixed"), 4.0, False), (dict(CAR, scheduling="fixed"), 10.0, False),
    (dict(CAR, scheduling="fixed"), 20.0, False),
    (SMALL, 3.0, True), (SMALL, 6.0, True), (CAR, 10.0, True), (CAR, 20.0, True), (CAR, 40.0, True),
])
def test_linearised_closed_loop_stability(parameters, vx, stable):
    radius = closed_loop_spectral_radius(parameters, vx)
    assert (radius < 1.0) == stable
    if parameters.get("scheduling") != "fixed":
        assert radius < 0.95


def test_the_plants_y_is_not_the_lateral_position():
    # y integrates the body-frame lateral velocity: after a 1 m lane change it is back near 0,
    # while Y (tracked by the controller) is 1 m to the left
    log, _ = closed_loop(SMALL, 1.0, 20.0)
    assert abs(log["Y"][-1] - 1.0) < 1e-3
    assert np.abs(log["y"]).max() < 0.05 and abs(log["y"][-1]) < 1e-3


def test_a_speed_change_is_followed_by_the_scheduled_model():
    # the plant runs at 3 m/s while the controller is told 2 m/s for 3 s, then 3 m/s
    log, _ = closed_loop(SMALL, 3.0, 8.0, controller_vx=lambda t: 2.0 if t < 3.0 else 3.0)
    assert set(np.unique(log["vx_model"])) == {2.0, 3.0}
    assert tracking(log)[0] < 5e-3
