"""Paper 2's lateral MPC in closed loop with the real StepperActuator and BicycleLateral FMUs."""

import numpy as np
import pytest
from project import SCENARIOS

from cosim.runner import run_system
from cosim.system import load_system


def run(name, overrides=None, edit=None):
    system = load_system(SCENARIOS / name, overrides)
    if edit is not None:
        edit(system)
    result = run_system(system)
    assert result.ok, result.error
    return system, result


def decided(frame, column, every=10):
    """The controller's samples (every 10th row at 10 ms / 0.1 s, the stop time excluded): the value
    decided at t_k, in the row of t_k."""
    return frame[column].to_numpy()[0:-1:every]


@pytest.fixture(scope="module")
def lane_change_1ms(built_fmus):
    return run("paper2_lane_change_1ms.yaml")


def test_lane_change_at_1ms_small_car_ends_within_5cm_and_stays_on_the_road(lane_change_1ms):
    system, result = lane_change_1ms
    m, frame = result.metrics, result.frame
    resolved = system.participants["mpc"].controller.config.resolved
    assert resolved["lane_width"] == 1.0 and m["final_lateral_error"] < 0.05
    assert abs(frame["plant.Y"].iloc[-1] - 1.0) < 0.05  # in the centre of the left lane
    half = resolved["car_width"] / 2
    right_edge, left_edge = -0.5 * resolved["lane_width"], 1.5 * resolved["lane_width"]
    assert (frame["plant.Y"] - half > right_edge).all() and (frame["plant.Y"] + half < left_edge).all()
    assert m["min_road_margin"] > 0


def test_steering_respects_angle_and_rate_bounds_and_the_stepper_quantises(lane_change_1ms):
    system, result = lane_change_1ms
    frame = result.frame
    config = system.participants["mpc"].controller.config.resolved
    cmd = decided(frame, "mpc.delta_cmd")
    assert np.abs(cmd).max() <= config["delta_max"] + 1e-12
    rates = np.abs(np.diff(np.concatenate([[0.0], cmd]))) / 0.1
    assert rates.max() <= config["delta_rate_max"] + 1e-9
    q = 0.031415926535897934 / (4.0 * 8)  # step_angle / (gear_ratio microsteps) of the run file
    actual = frame["actuator.delta"].to_numpy()
    np.testing.assert_allclose(actual / q, np.round(actual / q), atol=1e-9)  # whole steps only
    assert len(np.unique(np.round(actual / q))) > 10  # and it really moved


@pytest.mark.parametrize("scheduling,completes", [("scheduled", True), ("fixed", False)])
def test_at_3ms_the_scheduled_controller_completes_the_lane_change(built_fmus, scheduling, completes):
    _, result = run("paper2_lane_change_3ms.yaml", {"mpc": {"scheduling": scheduling}})
    m = result.metrics
    assert m["min_road_margin"] > 0
    if completes:
        assert m["final_lateral_error"] < 0.05 and m["max_lateral_error"] < 0.05
    else:  # the model linearised at 1 m/s cuts the corner and creeps back: a large error on the way
        assert m["max_lateral_error"] > 0.2


def corners(X, Y, psi, length, width):
    c, s = np.cos(psi), np.sin(psi)
    local = np.array([[1, 1], [1, -1], [-1, -1], [-1, 1]]) * [length / 2, width / 2]
    return np.array([[X + c * a - s * b, Y + s * a + c * b] for a, b in local])


def separated(p, q):
    """True if convex polygons p and q (corner arrays) do not overlap (separating-axis theorem)."""
    for poly in (p, q):
        for i in range(len(poly)):
            edge = poly[(i + 1) % len(poly)] - poly[i]
            axis = np.array([-edge[1], edge[0]])
            a, b = p @ axis, q @ axis
            if a.max() < b.min() or b.max() < a.min():
                return True
    return False


def test_obstacle_clearance_stays_positive_in_the_fmu_plant(built_fmus):
    system, result = run("paper2_obstacle.yaml")
    frame = result.frame
    assert result.metrics["min_obstacle_clearance"] > 0
    # independently of the controller: the car's rotated body never intersects the obstacle
    # (separating-axis test of two rectangles, written here from the plant's X, Y, psi)
    r = system.participants["mpc"].controller.config.resolved
    obstacle_Y = (r["obstacle_lane"] - r["start_lane"]) * r["lane_width"]
    obstacle = corners(r["obstacle_X"], obstacle_Y, 0.0, r["obstacle_length"], r["obstacle_width"])
    for X, Y, psi in frame[["plant.X", "plant.Y", "plant.psi"]].to_numpy():
        assert separated(corners(X, Y, psi, r["car_length"], r["car_width"]), obstacle), (X, Y, psi)
    assert frame["plant.X"].iloc[-1] > r["obstacle_X"] + 20  # it really drove past the obstacle
    assert abs(frame["plant.Y"].iloc[-1] - r["lane_width"]) < 0.05  # and settled in the adjacent lane


def test_estimator_removes_the_offset_of_a_plant_with_30_percent_lower_cf_and_a_steering_bias(built_fmus):
    """Plant Cf is 30 % below the controller's and the steering linkage is misaligned by 2 deg
    (the connection actuator.delta -> plant.delta adds an offset). Without the estimator the car
    settles off the lane centre; with it, the steering-bias estimate removes the offset."""
    bias = np.radians(2.0)

    def misalign(system):
        for i, c in enumerate(system.connections):
            if str(c.target) == "plant.delta":
                system.connections[i] = type(c)(c.source, c.target, 1.0, bias, None)

    low_cf = {"plant": {"Cf": 0.7 * 47.0}}
    _, with_kf = run("paper2_lane_change_1ms.yaml", low_cf, misalign)
    _, without = run("paper2_lane_change_1ms.yaml", {**low_cf, "mpc": {"estimator": "none"}}, misalign)
    assert with_kf.metrics["final_lateral_error"] < 0.005
    assert without.metrics["final_lateral_error"] > 0.01
    assert decided(with_kf.frame, "mpc.d_delta")[-1] == pytest.approx(bias, rel=0.1)
