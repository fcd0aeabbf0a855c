"""Static obstacle (MathWorks' setup): clearance in the simulated plant, not only in the prediction.

The plant's clearance is evaluated at every communication step (10 ms) from the Python plant's
state with :func:`controllers.lateral.reference.rectangle_clearance` (signed distance between the
rotated body and the obstacle; the definition is tested in test_mpc_lateral_reference.py).
"""

from __future__ import annotations

import numpy as np
import pytest
from lateral_plant import closed_loop

from controllers.lateral.reference import NO_OBSTACLE_CLEARANCE

MATHWORKS = {"parameter_set": "passenger_car", "scenario": "obstacle", "lanes": 3, "start_lane": 1}


def test_mathworks_setup_at_10_mps_passes_the_obstacle_in_the_left_lane():
    log, mpc = closed_loop(MATHWORKS, 10.0, 10.0)
    r = mpc.config.resolved
    assert (r["lane_width"], r["obstacle_X"], r["obstacle_length"], r["obstacle_width"]) == (4.0, 50.0, 5.0, 2.0)
    assert (r["safe_zone_half_length"], r["safe_zone_half_width"], r["detection_distance"]) == (5.0, 4.0, 30.0)
    assert log["aborted_at"] is None and not log["fallback"].any()
    assert np.min(log["fine_clearance"]) > 1.5  # about the 2 m lateral gap between the lane centres
    passing = np.abs(log["fine_X"] - 50.0) < 5.0
    assert log["fine_Y"][passing].min() > 3.9
    # the controller reports the same measure from its inputs (at the sample instants)
    np.testing.assert_allclose(log["clearance_min"][-1], np.min(log["clearance"]))
    assert log["clearance_min"][-1] >= np.min(log["fine_clearance"]) - 1e-9
    assert abs(log["Y"][-1] - 4.0) < 1e-3  # stays in the passing lane
    detected = log["X"] >= 20.0
    assert np.all(log["y_ref"][~detected] == 0.0) and log["y_ref"][detected][-1] == 4.0


def test_late_detection_activates_the_soft_constraint_and_the_plant_keeps_clear():
    # detected 15 m ahead at 10 m/s: the reference alone comes too late, the bound binds
    log, _ = closed_loop(dict(MATHWORKS, detection_distance=15.0), 10.0, 10.0)
    assert log["aborted_at"] is None and not log["fallback"].any()
    assert log["slack"].max() > 0.1  # the plan violates the bound: the slack keeps the QP feasible
    assert np.min(log["fine_clearance"]) > 0.3  # ... and the real car does not touch the obstacle


@pytest.mark.parametrize("vx", [1.0, 3.0])
def test_small_car_avoids_its_obstacle(vx):
    params = {"parameter_set": "small_car", "scenario": "obstacle", "lanes": 3, "start_lane": 1}
    log, mpc = closed_loop(params, vx, 20.0 / vx + 2.0)
    r = mpc.config.resolved
    assert (r["obstacle_X"], r["detection_distance"], r["obstacle_length"]) == (12.0, 7.0, 0.55)
    assert np.min(log["fine_clearance"]) > 0.5 and abs(log["Y"][-1] - 1.0) < 1e-3


def test_clearance_is_a_large_number_without_an_obstacle():
    log, _ = closed_loop({"parameter_set": "small_car"}, 1.0, 1.0)
    assert np.all(log["clearance"] == NO_OBSTACLE_CLEARANCE)
    assert np.all(log["clearance_min"] == NO_OBSTACLE_CLEARANCE)
