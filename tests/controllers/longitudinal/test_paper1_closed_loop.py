"""Paper 1's MPC in closed loop with the real VehicleLongitudinal FMU, through the orchestrator."""

import json
import math
import textwrap

import numpy as np
import pandas as pd
import pytest
from longitudinal_runs import step_road_text
from project import SCENARIOS

import controllers
from cosim.runner import run_system
from cosim.scenario import parse_run_text
from cosim.studies.compare import cost_reduction, run_comparison
from cosim.system import build_system, load_system


def step_run(fmu, mpc_params, stop=40.0):
    text = step_road_text(fmu, mpc_params, 15.0, 5, 15, 20, stop, "plant.v, mpc.u, mpc.du, mpc.J, mpc.fallback")
    result = run_system(build_system(parse_run_text(text, "step.yaml")))
    assert result.ok, result.error
    return result.frame


@pytest.mark.parametrize("suffix", ["", "-fmi3"])
def test_speed_step_has_no_steady_state_offset_when_w3_is_zero(built_fmus, suffix):
    frame = step_run(built_fmus["VehicleLongitudinal" + suffix],
                     "{weights: fixed, W: [0.5, 0.2, 0.0, 0.3]}")
    late = frame[frame["time"] > 30.0]
    assert np.abs(late["plant.v"] - 20.0).max() < 1e-3
    assert frame["plant.v"].iloc[50] < 15.5  # the step really happened at 5 s
    # With W3 > 0 the absolute input is penalised and a steady offset remains (the contrast).
    offset = step_run(built_fmus["VehicleLongitudinal" + suffix], "{weights: fixed, W: [0.4, 0.2, 0.2, 0.2]}")
    assert abs(offset["plant.v"].iloc[-1] - 20.0) > 0.05


@pytest.fixture(scope="module")
def paper1_runs(built_fmus, tmp_path_factory):
    out = tmp_path_factory.mktemp("paper1")
    runs = {}
    for name in ("adaptive", "fixed"):
        system = load_system(SCENARIOS / f"paper1_{name}.yaml")
        result = run_system(system, out / name)
        assert result.ok, result.error
        runs[name] = (system, result, out / name)
    return runs


@pytest.mark.parametrize("name", ["adaptive", "fixed"])
def test_u_and_du_never_leave_their_bounds(paper1_runs, name):
    system, result, _ = paper1_runs[name]
    config = system.participants["mpc"].controller.config
    frame = result.frame
    assert frame["mpc.u"].between(config.u_min, config.u_max).all()
    assert frame["mpc.du"].between(config.du_min, config.du_max).all()
    # the increments really are the differences of the applied inputs (row t_k: u_k = u_{k-1} + du_k;
    # the last row, at the stop time, repeats the last command)
    u, du = frame["mpc.u"].to_numpy()[:-1], frame["mpc.du"].to_numpy()[:-1]
    np.testing.assert_allclose(np.diff(u), du[1:], atol=1e-12)
    assert u[0] == pytest.approx(du[0], abs=1e-12)  # the first sample starts from u_{-1} = 0
    assert (frame["mpc.fallback"] == 0).all() and (frame["mpc.status"] == 1).all()


def test_the_first_row_holds_the_first_samples_weights(paper1_runs):
    """Row t_0 holds what the controller decided at t_0 (docs/orchestrator.md, "Recording"): the
    weights of Tables I and II for the road at t_0, summing to 1, and the solver's status."""
    system, result, _ = paper1_runs["adaptive"]
    first = result.frame.iloc[0]
    weights = first[["mpc.W1", "mpc.W2", "mpc.W3", "mpc.W4"]].to_numpy(dtype=float)
    assert first["time"] == 0.0 and weights.sum() == pytest.approx(1.0, abs=1e-12)
    table = controllers.create("longitudinal_mpc", {})._adaptive
    np.testing.assert_array_equal(weights, table.weights(first["mpc.theta"], first["mpc.s"]))
    assert first["mpc.status"] == 1  # a solved QP (OSQP: solved), not the zeros before a first sample


def test_adaptive_weights_switch_exactly_at_the_row_limits(paper1_runs):
    _, result, _ = paper1_runs["adaptive"]
    frame = result.frame
    theta, s = frame["mpc.theta"].to_numpy(), frame["mpc.s"].to_numpy()
    weights = frame[["mpc.W1", "mpc.W2", "mpc.W3", "mpc.W4"]].to_numpy()
    table = controllers.create("longitudinal_mpc", {})._adaptive
    expected = np.array([table.weights(a, b) for a, b in zip(theta, s)])
    np.testing.assert_allclose(weights, expected, rtol=0, atol=1e-15)
    np.testing.assert_allclose(weights.sum(axis=1), 1.0, atol=1e-12)
    # the road visits every row of both tables
    deg = np.degrees(theta)
    assert (deg < -10).any() and (np.abs(deg) <= 10).any() and (deg > 10).any()
    for low, high in ((-1, 0), (0, 0.2), (0.2, 0.5), (0.5, 0.8), (0.8, 1.0001)):
        assert ((s >= low) & (s < high)).any(), (low, high)
    # switching happens at the row limit: the grade passes 10 deg inside the first ramp (20-23 s)
    changed = np.flatnonzero(np.any(np.diff(weights, axis=0) != 0, axis=1)) + 1
    crossing = np.flatnonzero((deg[:-1] <= 10) & (deg[1:] > 10)) + 1
    assert set(crossing) <= set(changed)


def test_metrics_json_has_the_documented_keys(paper1_runs):
    _, result, out = paper1_runs["adaptive"]
    metrics = json.loads((out / "metrics.json").read_text())
    for key in ("rms_speed_error", "max_speed_error", "effort", "jerk", "solve_time_median",
                "solve_time_p99", "total_cost"):
        assert math.isfinite(metrics[key]), key
    frame = result.frame
    # recomputed independently from the recorded columns: each row holds the controller's decision
    # and the speed it measured; the last row (the stop time) decides nothing
    decisions = frame.iloc[:-1]
    error = decisions["mpc.v_ref"].to_numpy() - decisions["plant.v"].to_numpy()
    assert metrics["rms_speed_error"] == pytest.approx(np.sqrt(np.mean(error**2)), rel=1e-12)
    assert metrics["effort"] == pytest.approx(np.sum(decisions["mpc.u"].to_numpy() ** 2), rel=1e-12)
    assert metrics["total_cost"] == pytest.approx(decisions["mpc.J"].sum(), rel=1e-12)
    assert 0 < metrics["solve_time_median"] <= metrics["solve_time_p99"] <= metrics["solve_time_max"]


def test_compare_writes_figure_and_eq13_table(built_fmus, tmp_path):
    comparison = tmp_path / "compare.yaml"
    comparison.write_text(textwrap.dedent(f"""\
        name: mini
        figure: longitudinal
        reference: adaptive
        runs:
          adaptive: {{run: "{SCENARIOS / 'paper1_adaptive.yaml'}"}}
          equal: {{run: "{SCENARIOS / 'paper1_fixed.yaml'}", label: "fixed equal"}}
          tracking: {{run: "{SCENARIOS / 'paper1_fixed.yaml'}", set: {{mpc.W: [0.7, 0.1, 0.1, 0.1]}}}}
        """))
    summary = run_comparison(comparison, tmp_path / "out")
    rows = {row["run"]: row for row in summary["rows"]}
    for baseline in ("equal", "tracking"):
        adaptive_j = pd.read_csv(tmp_path / "out" / "adaptive" / "results.csv")["mpc.J"].iloc[:-1].sum()
        baseline_j = pd.read_csv(tmp_path / "out" / baseline / "results.csv")["mpc.J"].iloc[:-1].sum()
        assert rows[baseline]["eq13_cost_reduction_percent"] == pytest.approx(
            (baseline_j - adaptive_j) / baseline_j * 100, rel=1e-9)
    assert rows["equal"]["eq13_cost_reduction_percent"] != rows["tracking"]["eq13_cost_reduction_percent"]
    assert (tmp_path / "out" / "comparison.png").stat().st_size > 50_000
    table = (tmp_path / "out" / "metrics.md").read_text()
    assert "| fixed equal |" in table and "eq 13 DJ [%]" in table
    assert cost_reduction(50.0, 100.0) == 50.0 and math.isnan(cost_reduction(1.0, 0.0))


def test_comparison_file_problems_are_listed_with_lines(tmp_path):
    from cosim.errors import ConfigError
    from cosim.studies.compare import load_comparison

    bad = tmp_path / "bad.yaml"
    bad.write_text("reference: nope\nfigure: longitudnal\nruns:\n  a: {run: missing.yaml, sett: {}}\n")
    with pytest.raises(ConfigError) as info:
        load_comparison(bad)
    found = [str(p) for p in info.value.problems]
    assert any(":4 runs.a.sett: unknown key 'sett' (did you mean 'set'?)" in p for p in found), found
    assert any("runs.a.run: run file not found" in p for p in found), found
    assert any(":1 reference: 'nope' is not one of the runs" in p for p in found), found
    assert any(":2 figure: must be one of" in p and "did you mean 'longitudinal'" in p for p in found), found
