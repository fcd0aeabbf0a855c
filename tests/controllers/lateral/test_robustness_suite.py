"""The robustness envelope of the lateral MPC as a suite (scenarios/validate_lateral_robust.yaml):
the nine +-30 % stiffness corners x four speeds x lane change and obstacle x both plants, with
the adaptive MPC. Runs in CI on the suite's two local workers (about 30 s on 2 cores)."""

import numpy as np
import pandas as pd
import pytest
from project import SCENARIOS

import controllers
from controllers.base import ParameterError
from controllers.lateral.reference import Obstacle, rectangle_clearance
from cosim.validate import load_suite, run_suite

SUITE = SCENARIOS / "validate_lateral_robust.yaml"


@pytest.fixture(scope="module")
def robust(built_fmus, tmp_path_factory):
    out = tmp_path_factory.mktemp("robust")
    return run_suite(SUITE, out, workers=2), out


def test_the_suite_covers_the_envelope_the_issue_names():
    suite = load_suite(SUITE)
    axes = [dict(r.axes) for r in suite.runs]
    assert len(axes) == 144
    corners = {a["stiffness"] for a in axes}
    assert corners == {f"{f}/{r}" for f in ("0.7", "1", "1.3") for r in ("0.7", "1", "1.3")}
    assert {(a["car"], a["speed"]) for a in axes} == {("car", "10"), ("car", "20"), ("small_car", "1"),
                                                      ("small_car", "3")}
    assert {a["manoeuvre"] for a in axes} == {"lane_change", "obstacle"}
    assert {a["plant"] for a in axes} == {"linear", "pacejka"}
    assert all(r.overrides["mpc"]["adaptation"] == "stiffness" for r in suite.runs)


def test_the_adaptive_mpc_passes_every_run_and_every_criterion(robust):
    result, out = robust
    assert result.passed, [(v.run, v.criterion, v.message) for v in result.verdicts if v.status != "pass"][:10]
    by_criterion = pd.Series([v.criterion for v in result.verdicts]).value_counts().to_dict()
    # four criteria for every run, the clearance for the 72 obstacle runs only
    assert by_criterion == {"final_error": 144, "settled_error": 144, "settled_steering": 144, "no_fallback": 144,
                            "clearance": 72}
    assert "**PASSED**" in (out / "summary.md").read_text()


def test_the_clearance_is_checked_at_every_plant_sample(robust):
    """The monitor's clearance in the row of t_k is the body-obstacle distance of the pose at t_k
    (the row holds what the monitor computed at t_k), for every 10 ms row but the last (the stop
    time, where it computes nothing): recomputed here from the recorded pose."""
    result, out = robust
    label = "car=car,manoeuvre=obstacle,plant=pacejka,speed=10,stiffness=1.3/0.7"
    task = next(t for t in result.suite.runs if t.label == label)
    frame = pd.read_parquet(out / "runs" / task.digest / "results.parquet")
    assert np.allclose(np.diff(frame["time"]), 0.01)
    obstacle = Obstacle(50.0, 0.0, 5.0, 2.0, 5.0, 4.0, 30.0)
    pose = frame[["plant.X", "plant.Y", "plant.psi"]].to_numpy()
    expected = [rectangle_clearance(X, Y, psi, 5.0, 2.0, obstacle) for X, Y, psi in pose[:-1]]
    np.testing.assert_allclose(frame["monitor.clearance"].to_numpy()[:-1], expected, rtol=0, atol=1e-12)
    assert 0.5 < min(expected) < 3.0  # the car passed beside the obstacle, not far away


def test_the_clearance_monitor_is_a_plain_geometric_participant():
    monitor = controllers.create("obstacle_clearance", {"obstacle_X": 50.0, "obstacle_Y": 0.0})
    assert monitor.sample_period == 0.01
    assert monitor.step(0.0, {"X": 50.0, "Y": 4.0, "psi": 0.0})["clearance"] == pytest.approx(2.0)
    out = monitor.step(0.01, {"X": 50.0, "Y": 1.5, "psi": 0.0})  # overlapping: the penetration depth
    assert out["clearance"] == pytest.approx(-0.5) and out["clearance_min"] == pytest.approx(-0.5)
    with pytest.raises(ParameterError, match="'car_width' must be a finite number > 0"):
        controllers.create("obstacle_clearance", {"car_width": 0.0})
    with pytest.raises(ValueError, match="pose must be finite"):
        monitor.step(0.02, {"X": float("nan"), "Y": 0.0, "psi": 0.0})
