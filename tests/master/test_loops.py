"""Algebraic loops under Gauss-Seidel (cosim/master/loops.py) on the zoo's ZooFeedthrough:
y1 = k u1 + c and y2 = u2 with direct feedthrough, z the sum of h y1 (a state)."""

from __future__ import annotations

import json
import textwrap

import numpy as np
import pandas as pd
import pytest

from cosim.cli import main
from cosim.errors import AlgebraicLoopError, ConfigError
from cosim.runner import run_system
from cosim.scenario import parse_run_text
from cosim.system import build_system

KA, CA, KB, CB = 0.5, 1.0, -0.4, 2.0
FIXED_A = (KA * CB + CA) / (1 - KA * KB)  # a.y1 = ka (kb a.y1 + cb) + ca
FIXED_B = KB * FIXED_A + CB


def loop_run(fmu, loops: str = "", stop: float = 1.0, extra: str = "", algorithm: str = "gauss-seidel"):
    return textwrap.dedent(f"""\
        time: {{start: 0, stop: {stop}, step: 0.1}}
        algorithm: {algorithm}
        {loops}
        participants:
          a: {{fmu: "{fmu}", parameters: {{k: {KA}, c: {CA}}}}}
          b: {{fmu: "{fmu}", parameters: {{k: {KB}, c: {CB}}}}}
        connections:
          - {{from: a.y1, to: b.u1}}
          - {{from: b.y1, to: a.u1}}
        {extra}
        """)


def run_text(text, tmp_path, name="loop.yaml"):
    return run_system(build_system(parse_run_text(text, tmp_path / name)), tmp_path / "out")


@pytest.fixture(params=["ZooFeedthrough", "ZooFeedthrough-fmi3"])
def feedthrough(zoo_fmus, request):
    return zoo_fmus[request.param]


def test_a_true_loop_is_refused_before_the_run_naming_the_alternatives(feedthrough, tmp_path, capsys):
    path = tmp_path / "loop.yaml"
    path.write_text(loop_run(feedthrough))
    assert main(["check", str(path)]) == 1
    err = capsys.readouterr().err
    assert "algebraic loop through direct feedthrough: a.y1 -> b.u1, then b.y1 -> a.u1" in err
    assert "'loops: delay'" in err and "'loops: iterate'" in err


def test_iterate_converges_to_the_fixed_point_at_every_step_from_restored_states(feedthrough, tmp_path):
    result = run_text(loop_run(feedthrough, "loops: {policy: iterate, tolerance: 1.0e-12}"), tmp_path)
    assert result.ok, result.error
    frame = result.frame.iloc[1:]  # the row at t = 0 is the initialisation's, before any iteration
    assert np.abs(frame["a.y1"] - FIXED_A).max() < 1e-11 and np.abs(frame["b.y1"] - FIXED_B).max() < 1e-11
    # z sums h y1 once per step: the repeated steps were taken from the restored state
    steps = np.arange(1, len(frame) + 1)
    assert np.abs(frame["a.z"].to_numpy() - 0.1 * FIXED_A * steps).max() < 1e-10
    loops = json.loads((tmp_path / "out" / "run.json").read_text())["loops"]
    assert loops["policy"] == "iterate" and loops["blocks"] == [{"participants": ["a", "b"], "torn": ["a.y1 -> b.u1"]}]
    assert loops["iterations"]["steps"] == 10 and 2 <= loops["iterations"]["max"] <= 50


def test_iterate_fails_clearly_when_it_does_not_converge(feedthrough, tmp_path):
    text = loop_run(feedthrough, "loops: {policy: iterate, max_iterations: 3}").replace(f"k: {KB}", "k: -3.0")
    result = run_text(text, tmp_path)  # |ka kb| = 1.5: the fixed-point map does not contract
    assert isinstance(result.error, AlgebraicLoopError)
    assert "loops: iterate did not converge at t = 0 s within 3 iterations: the value on a.y1 -> b.u1" in str(result.error)
    assert result.metadata["status"] == "failed"


def test_delay_carries_the_previous_value_on_the_broken_connection(feedthrough, tmp_path):
    result = run_text(loop_run(feedthrough, "loops: delay"), tmp_path)
    assert result.ok, result.error
    f = result.frame
    assert result.metadata["loops"]["delayed"] == {"a.y1 -> b.u1": "breaks the algebraic loop (loops: delay)"}
    # b steps first with a.y1(t_k) (the Jacobi value on the broken edge); a then sees b's new y1
    b_expected = KB * f["a.y1"].to_numpy()[:-1] + CB
    assert np.array_equal(f["b.y1"].to_numpy()[1:], b_expected)
    assert np.allclose(f["a.y1"].to_numpy()[1:], KA * f["b.y1"].to_numpy()[1:] + CA, rtol=0, atol=1e-15)


def test_delay_at_the_connection_the_run_names(feedthrough, tmp_path):
    result = run_text(loop_run(feedthrough, "loops: {policy: delay, break: [b.y1 -> a.u1]}"), tmp_path)
    assert result.ok and list(result.metadata["loops"]["delayed"]) == ["b.y1 -> a.u1"]
    assert result.metadata["step_order"] == ["a", "b"]
    with pytest.raises(ConfigError, match="loops.policy: must be one of error, delay, iterate"):
        build_system(parse_run_text(loop_run(feedthrough, "loops: retry"), tmp_path / "x.yaml"))
    with pytest.raises(AlgebraicLoopError, match="loops.break names no connection of the run: b.y2 -> a.u2"):
        build_system(parse_run_text(loop_run(feedthrough, "loops: {policy: delay, break: [b.y2 -> a.u2]}"),
                                    tmp_path / "x.yaml")).algorithm()


def test_outputs_that_do_not_depend_on_the_connected_inputs_are_no_loop(feedthrough, tmp_path):
    """a.y1 (from a.u1) drives b.u1 and b.y2 (from b.u2) drives a.u2: the participants form a cycle,
    the variables do not. Before the per-variable analysis this was refused as a loop."""
    text = textwrap.dedent(f"""\
        time: {{start: 0, stop: 0.3, step: 0.1}}
        participants:
          a: {{fmu: "{feedthrough}", parameters: {{k: {KA}, c: {CA}}}}}
          b: {{fmu: "{feedthrough}", parameters: {{k: {KB}, c: {CB}}}}}
          src: {{source: {{s1: {{profile: constant, value: 3.0}}, s2: {{profile: constant, value: 5.0}}}}}}
        connections:
          - {{from: src.s1, to: a.u1}}
          - {{from: src.s2, to: b.u2}}
          - {{from: a.y1, to: b.u1}}
          - {{from: b.y2, to: a.u2}}
        """)
    result = run_text(text, tmp_path)
    assert result.ok, result.error
    last = result.frame.iloc[-1]
    assert last["a.y1"] == KA * 3.0 + CA and last["b.y1"] == KB * (KA * 3.0 + CA) + CB  # fresh values
    delayed = result.metadata["loops"]["delayed"]  # one of the two (neither changes the instant's values)
    assert len(delayed) == 1 and set(delayed) <= {"a.y1 -> b.u1", "b.y2 -> a.u2"}
    assert next(iter(delayed.values())).startswith("no algebraic loop")


def test_jacobi_needs_no_loop_policy(feedthrough, tmp_path):
    result = run_text(loop_run(feedthrough, algorithm="jacobi"), tmp_path)
    assert result.ok
    frame = pd.DataFrame(result.frame)
    assert frame["b.y1"].iloc[1] == KB * frame["a.y1"].iloc[0] + CB  # both edges carry t_k values


def test_iterate_refuses_participants_that_cannot_restore_their_state(built_fmus, zoo_fmus, tmp_path):
    fmu = zoo_fmus["ZooFeedthrough"]
    text = textwrap.dedent(f"""\
        time: {{start: 0, stop: 1, step: 0.1}}
        loops: iterate
        participants:
          a: {{fmu: "{fmu}"}}
          c: {{controller: pi_speed}}
        connections:
          - {{from: a.y1, to: c.v, scale: 1.0}}
          - {{from: c.u, to: a.u1, scale: 1.0}}
        """)
    with pytest.raises(AlgebraicLoopError, match="'c' cannot: it cannot save and restore its state"):
        build_system(parse_run_text(text, tmp_path / "x.yaml")).algorithm()
