"""FMI semantics on the conformance zoo: termination requests, the tolerance, settable initial
states, Model Exchange (events, ME-only FMUs), each against fmpy as the oracle."""

from __future__ import annotations

import json
import textwrap

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy_reference import cs_on_grid

from cosim.cli import main
from cosim.errors import ConfigError
from cosim.runner import run_system
from cosim.scenario import parse_run_text
from cosim.system import build_system

VERSIONS = ["", "-fmi3"]


def run(text: str, out=None):
    return run_system(build_system(parse_run_text(textwrap.dedent(text), "zoo.yaml")), out)


def on_grid(reference, times):
    """The rows of an fmpy result at the given times (fmpy also records at events)."""
    index = [int(np.flatnonzero(np.isclose(reference["time"], t, rtol=0, atol=1e-9))[-1]) for t in times]
    return reference[index]


# ------------------------------------------------------------------------------------------------
# Termination


@pytest.mark.parametrize("interface", ["co-simulation", "model-exchange"])
@pytest.mark.parametrize("suffix", VERSIONS)
def test_a_termination_request_ends_the_run_cleanly_with_every_step_kept(zoo_fmus, suffix, interface, tmp_path):
    fmu = zoo_fmus[f"ZooTerminate{suffix}"]
    text = f"""\
        time: {{start: 0, stop: 2, step: 0.1}}
        participants:
          t: {{fmu: '{fmu}', interface: {interface}}}
        """
    (tmp_path / "run.yaml").write_text(textwrap.dedent(text))
    assert main(["run", str(tmp_path / "run.yaml"), "--out", str(tmp_path / "out")]) == 0  # not a failure
    meta = json.loads((tmp_path / "out" / "run.json").read_text())
    assert meta["status"] == "terminated"
    assert meta["termination"]["participant"] == "t" and meta["termination"]["time"] == pytest.approx(0.5)
    assert meta["steps_completed"] == 5 and meta["steps_total"] == 20
    result = run(text)
    assert result.ok and result.metadata["status"] == "terminated"
    fmi_type = "CoSimulation" if interface == "co-simulation" else "ModelExchange"
    reference = simulate_fmu(str(fmu), fmi_type=fmi_type, output_interval=0.1, stop_time=2)
    assert result.frame["time"].tolist() == pytest.approx(reference["time"].tolist())  # 0 .. 0.5, as fmpy
    np.testing.assert_allclose(result.frame["t.x"], reference["x"], rtol=0, atol=1e-12)


def test_a_request_inside_a_step_keeps_only_the_completed_steps(zoo_fmus):
    result = run(f"""\
        time: {{start: 0, stop: 2, step: 0.1}}
        participants:
          t: {{fmu: '{zoo_fmus["ZooTerminate"]}', parameters: {{terminate_at: 0.55}}}}
        """)
    assert result.metadata["status"] == "terminated"
    assert result.metadata["termination"]["time"] == pytest.approx(0.55)  # fmi2LastSuccessfulTime
    assert result.frame["time"].iloc[-1] == pytest.approx(0.5)  # the step to 0.6 did not complete


# ------------------------------------------------------------------------------------------------
# Tolerance


@pytest.mark.parametrize("suffix", VERSIONS)
def test_the_default_experiment_tolerance_is_passed_and_a_run_file_tolerance_overrides_it(zoo_fmus, suffix):
    fmu = zoo_fmus[f"ZooTolerance{suffix}"]
    text = f"""\
        time: {{start: 0, stop: 20, step: 0.1}}
        participants:
          v: {{fmu: '{fmu}'EXTRA}}
        """
    default = run(text.replace("EXTRA", "")).frame["v.x0"].to_numpy()
    tight = run(text.replace("EXTRA", ", tolerance: 1.0e-8")).frame["v.x0"].to_numpy()
    # cosim passes the DefaultExperiment's tolerance (1e-4), as fmpy does: bit-identical on the
    # same grid, and within a few ulps of simulate_fmu's own grid (fmpy_reference)
    assert default.tolist() == cs_on_grid(fmu, ["x0"], 200, 10)[:, 1].tolist()
    assert tight.tolist() == cs_on_grid(fmu, ["x0"], 200, 10, tolerance=1e-8)[:, 1].tolist()
    np.testing.assert_allclose(default, simulate_fmu(str(fmu), output_interval=0.1)["x0"], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(tight, simulate_fmu(str(fmu), output_interval=0.1, relative_tolerance=1e-8)["x0"],
                               rtol=1e-12, atol=1e-12)
    assert np.max(np.abs(default - tight)) > 1e-4  # the internal solver's result depends on it
    with pytest.raises(ConfigError, match="participants.v.tolerance: must be > 0, got 0"):
        build_system(parse_run_text(textwrap.dedent(text.replace("EXTRA", ", tolerance: 0")), "zoo.yaml"))


# ------------------------------------------------------------------------------------------------
# Start values as FMI allows them


@pytest.mark.parametrize("suffix", VERSIONS)
def test_states_exposed_as_outputs_with_initial_exact_can_be_set(zoo_fmus, suffix):
    result = run(f"""\
        time: {{start: 0, stop: 3, step: 0.01}}
        participants:
          ball: {{fmu: '{zoo_fmus[f"ZooBouncingBall{suffix}"]}', parameters: {{h: 2.0, v: 1.0, e: 0.5}}}}
          vdp: {{fmu: '{zoo_fmus[f"ZooTolerance{suffix}"]}', parameters: {{x0: 1.5}}}}
        """)
    assert result.ok, result.error
    f = result.frame
    assert (f["ball.h"].iloc[0], f["ball.v"].iloc[0], f["vdp.x0"].iloc[0]) == (2.0, 1.0, 1.5)
    reference = cs_on_grid(zoo_fmus[f"ZooBouncingBall{suffix}"], ["h", "v"], 300, 100,
                           start_values={"h": 2.0, "v": 1.0, "e": 0.5})
    assert f["ball.h"].tolist() == reference[:, 1].tolist() and f["ball.v"].tolist() == reference[:, 2].tolist()
    fmpy_run = simulate_fmu(str(zoo_fmus[f"ZooBouncingBall{suffix}"]), output_interval=0.01, stop_time=3,
                            start_values={"h": 2.0, "v": 1.0, "e": 0.5})
    assert f["ball.bounces"].tolist() == fmpy_run["bounces"].tolist()
    np.testing.assert_allclose(f["ball.h"], fmpy_run["h"], rtol=0, atol=1e-9)


def test_variables_that_fmi_forbids_to_set_are_refused_with_the_rule(zoo_fmus):
    with pytest.raises(ConfigError) as info:
        build_system(parse_run_text(textwrap.dedent(f"""\
            time: {{stop: 1, step: 0.01}}
            participants:
              ball: {{fmu: '{zoo_fmus["ZooBouncingBall"]}', parameters: {{bounces: 3, time: 1, der(h): 0}}}}
            """), "zoo.yaml"))
    text = str(info.value)
    assert ("'bounces' cannot be set: it has causality 'output', variability 'discrete' and initial 'calculated'; "
            "FMI 2.0 lets a variable be set before or during initialisation only with initial 'exact' or "
            "'approx'") in text
    assert "'time' cannot be set: it is the independent variable (time); FMI 2.0 never lets it be set" in text
    assert "'der(h)' cannot be set: it has causality 'local'" in text


# ------------------------------------------------------------------------------------------------
# Model Exchange


@pytest.mark.parametrize("suffix", VERSIONS)
def test_model_exchange_with_state_and_time_events_matches_fmpy(zoo_fmus, suffix):
    fmu = zoo_fmus[f"ZooBouncingBall{suffix}"]
    result = run(f"""\
        time: {{start: 0, stop: 3, step: 0.01}}
        participants:
          ball: {{fmu: '{fmu}', interface: model-exchange}}
        """)
    assert result.ok, result.error
    f = result.frame
    reference = on_grid(simulate_fmu(str(fmu), fmi_type="ModelExchange", output_interval=0.01, stop_time=3),
                        f["time"].to_numpy())
    np.testing.assert_allclose(f["ball.h"], reference["h"], rtol=0, atol=1e-9)  # same solver and settings
    np.testing.assert_allclose(f["ball.v"], reference["v"], rtol=0, atol=1e-9)
    assert f["ball.bounces"].tolist() == reference["bounces"].tolist() and f["ball.bounces"].iloc[-1] == 6
    # the kick (time event at 2.25 s) happened: the ball left the ground again
    assert f.loc[f["time"] > 2.3, "ball.h"].max() > 0.5
    cs = run(f"time: {{start: 0, stop: 3, step: 0.01}}\nparticipants:\n  ball: {{fmu: '{fmu}'}}\n").frame
    assert np.max(np.abs(cs["ball.h"] - f["ball.h"])) < 5e-3  # doStep's own event location agrees


@pytest.mark.parametrize("suffix", VERSIONS)
def test_a_model_exchange_only_fmu_runs_with_its_inputs_and_matches_fmpy(zoo_fmus, suffix, tmp_path):
    fmu = zoo_fmus[f"ZooModelExchange{suffix}"]
    result = run(f"""\
        time: {{start: 0, stop: 10, step: 0.05}}
        participants:
          osc: {{fmu: '{fmu}'}}
          force: {{source: {{F: {{profile: step, times: [0, 2, 6], values: [0, 1, -0.5]}}}}}}
        connections:
          - {{from: force.F, to: osc.F}}
        """)
    assert result.ok, result.error
    f = result.frame
    signal = np.array([(0.0, 0.0), (2.0, 0.0), (2.0, 1.0), (6.0, 1.0), (6.0, -0.5), (10.0, -0.5)],
                      dtype=[("time", float), ("F", float)])
    reference = on_grid(simulate_fmu(str(fmu), output_interval=0.05, stop_time=10, input=signal),
                        f["time"].to_numpy())
    for name in ("x", "v"):
        np.testing.assert_allclose(f[f"osc.{name}"], reference[name], rtol=0, atol=1e-6)  # CVode at rtol 1e-5
    with pytest.raises(ConfigError, match="has no Co-Simulation interface"):
        build_system(parse_run_text(
            f"time: {{stop: 1, step: 0.05}}\nparticipants:\n  osc: {{fmu: '{fmu}', interface: co-simulation}}\n",
            "zoo.yaml"))
