"""Offset-free tracking: model-plant mismatch plus a constant disturbance, estimator on and off.

A cornering-stiffness mismatch alone leaves a straight lane keep undisturbed (nothing excites
it), so the plant also gets a constant lateral force (a road bank, ``m g sin(5 deg)``) or a
steering bias, on top of a front stiffness 30 % below the controller's.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from lateral_plant import closed_loop, with_stiffness

from controllers.lateral.bicycle_model import PARAMETER_SETS

CASES = [("small_car", 1.0, 30.0), ("passenger_car", 10.0, 30.0)]
BANK = math.radians(5.0)


def steady_offset(name, vx, duration, parameters, **disturbance):
    p = PARAMETER_SETS[name]
    log, _ = closed_loop(dict(parameters, parameter_set=name, scenario="lane_keep"), vx, duration,
                         plant=with_stiffness(p, 0.7), **disturbance)
    Y = log["Y"][-20:]  # the last 2 s
    assert np.ptp(Y) < 1e-3  # settled
    return float(np.mean(Y)), log


@pytest.mark.parametrize("name, vx, duration", CASES)
def test_estimator_removes_the_offset_of_a_side_force(name, vx, duration):
    force = PARAMETER_SETS[name].m * 9.81 * math.sin(BANK)
    with_estimator, log = steady_offset(name, vx, duration, {}, F_side=force)
    without, _ = steady_offset(name, vx, duration, {"estimator": "none"}, F_side=force)
    assert abs(with_estimator) < 1e-3
    assert abs(without) > 0.02  # about 2.5 cm: the plain MPC settles off the lane centre
    # the car crabs: the measured heading holds the sideslip the force needs; the estimator
    # attributes it to the heading disturbance, so the MPC does not fight it
    assert log["psi"][-1] == pytest.approx(log["d_psi"][-1], abs=1e-4)
    assert abs(log["psi"][-1]) > 5e-3


@pytest.mark.parametrize("name, vx, duration", CASES)
def test_estimator_removes_the_offset_of_a_steering_bias(name, vx, duration):
    with_estimator, log = steady_offset(name, vx, duration, {}, steering_bias=0.01)
    without, _ = steady_offset(name, vx, duration, {"estimator": "none"}, steering_bias=0.01)
    assert abs(with_estimator) < 1e-3 and abs(without) > 3e-3
    # the steering-bias estimate absorbs the bias and the stiffness error: the command cancels it
    assert log["delta_cmd"][-1] + log["d_delta"][-1] == pytest.approx(0.0, abs=2e-4)


@pytest.mark.parametrize("name, vx, duration", CASES)
def test_output_disturbances_alone_do_not_remove_the_offset(name, vx, duration):
    # the MPC toolbox's literal default (integrated noise on each measured output, where detectable:
    # on psi only) cannot explain a disturbance that needs a constant steering angle
    force = PARAMETER_SETS[name].m * 9.81 * math.sin(BANK)
    offset, _ = steady_offset(name, vx, duration, {"disturbance_model": "heading"}, F_side=force)
    assert abs(offset) > 0.1


def test_offset_free_with_the_measured_road_wheel_angle():
    force = PARAMETER_SETS["small_car"].m * 9.81 * math.sin(BANK)
    offset, _ = steady_offset("small_car", 1.0, 30.0, {"delta_source": "measured"}, F_side=force)
    assert abs(offset) < 1e-3


def test_lane_change_with_the_stiffness_mismatch_ends_in_the_target_lane():
    log, _ = closed_loop({"parameter_set": "small_car"}, 1.0, 20.0,
                         plant=with_stiffness(PARAMETER_SETS["small_car"], 0.7))
    assert abs(log["Y"][-1] - 1.0) < 1e-3
    assert np.abs(log["Y"] - log["y_ref"]).max() < 0.05
