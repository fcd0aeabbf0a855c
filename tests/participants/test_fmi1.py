"""FMI 1.0 Co-Simulation and Model Exchange FMUs (the zoo's FMI 1.0 builds) run in cosim as fmpy
runs them."""

from __future__ import annotations

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu

from cosim.runner import run_system
from cosim.scenario import parse_run_text
from cosim.system import build_system


def run(fmu, stop, step, parameters=""):
    text = f"time: {{start: 0, stop: {stop}, step: {step}}}\nparticipants:\n  z: {{fmu: '{fmu}'{parameters}}}\n"
    result = run_system(build_system(parse_run_text(text, "fmi1.yaml")))
    assert result.ok, result.error
    return result.frame


def test_the_zoo_has_fmi1_co_simulation_and_model_exchange_fmus(zoo_fmus):
    assert read_model_description(str(zoo_fmus["ZooTypes-fmi1-cs"])).fmiVersion == "1.0"
    assert read_model_description(str(zoo_fmus["ZooBouncingBall-fmi1-me"])).modelExchange is not None
    assert read_model_description(str(zoo_fmus["ZooBouncingBall-fmi1-me"])).coSimulation is None


def test_fmi1_co_simulation_with_every_fmi1_type_equals_fmpy(zoo_fmus):
    fmu = zoo_fmus["ZooTypes-fmi1-cs"]
    frame = run(fmu, 1, 0.1, ", parameters: {prefix: 'n', mode0: Fast, flag0: false}")
    reference = simulate_fmu(str(fmu), output_interval=0.1, stop_time=1,
                             start_values={"prefix": "n", "mode0": 3, "flag0": False})
    for name in reference.dtype.names[1:]:
        assert frame[f"z.{name}"].tolist() == reference[name].tolist(), name
    assert frame["z.label"].tolist()[-1] == "n10" and frame["z.flag"].tolist()[:2] == [False, True]


def test_fmi1_co_simulation_with_events_equals_the_fmi2_build(zoo_fmus):
    fmi1 = run(zoo_fmus["ZooBouncingBall-fmi1-cs"], 3, 0.01)
    fmi2 = run(zoo_fmus["ZooBouncingBall"], 3, 0.01)
    assert fmi1["z.h"].tolist() == fmi2["z.h"].tolist() and fmi1["z.bounces"].tolist() == fmi2["z.bounces"].tolist()
    reference = simulate_fmu(str(zoo_fmus["ZooBouncingBall-fmi1-cs"]), output_interval=0.01, stop_time=3)
    np.testing.assert_allclose(fmi1["z.h"], reference["h"], rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("parameters", ["", ", parameters: {h: 2.0, e: 0.6}"])
def test_fmi1_model_exchange_with_state_and_time_events_matches_fmpy(zoo_fmus, parameters):
    fmu = zoo_fmus["ZooBouncingBall-fmi1-me"]
    frame = run(fmu, 3, 0.01, parameters)
    start = {"h": 2.0, "e": 0.6} if parameters else {}
    reference = simulate_fmu(str(fmu), output_interval=0.01, stop_time=3, start_values=start)
    rows = [int(np.flatnonzero(np.isclose(reference["time"], t, rtol=0, atol=1e-9))[-1]) for t in frame["time"]]
    np.testing.assert_allclose(frame["z.h"], reference["h"][rows], rtol=0, atol=1e-9)
    assert frame["z.bounces"].tolist() == reference["bounces"][rows].tolist()
