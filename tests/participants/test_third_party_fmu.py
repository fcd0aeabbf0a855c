"""A user's third-party FMU (built with pythonfmu, not our framework) runs in our orchestrator."""

import textwrap

import numpy as np
import pytest
from project import TEST_FMU_SOURCES, require_module

from cosim.runner import run_system
from cosim.scenario import parse_run_text
from cosim.system import build_system


@pytest.fixture(scope="module")
def gain_fmu(tmp_path_factory):
    require_module("pythonfmu", "builds the third-party test FMU")

    from pythonfmu.builder import FmuBuilder

    out = tmp_path_factory.mktemp("gain")
    return FmuBuilder.build_FMU(TEST_FMU_SOURCES / "Gain.py", dest=out)


def test_third_party_fmu_in_a_chain_with_our_plant(gain_fmu, built_fmus):
    text = textwrap.dedent(f"""\
        time: {{stop: 1.0, step: 0.1}}
        participants:
          cmd: {{source: {{u: {{profile: piecewise_linear, times: [0, 1], values: [0, 0.1], unit: rad}}}}}}
          gain: {{fmu: "{gain_fmu}", parameters: {{k: 0.5}}}}
          plant: {{fmu: "{built_fmus['BicycleLateral']}", parameters: {{vx: 10.0}}}}
        connections:
          - {{from: cmd.u, to: gain.u}}
          - {{from: gain.y, to: plant.delta}}
        record: [gain.y, gain.count, gain.flag, plant.y]
        """)
    system = build_system(parse_run_text(text, "third_party.yaml"))
    assert system.fmus["gain"].generation_tool.lower().startswith("pythonfmu")
    result = run_system(system)
    assert result.ok, result.error
    frame = result.frame
    # gain.y after step k is k_gain * u(t_k) (computed in doStep from the input at t_k)
    t = frame["time"].to_numpy()
    np.testing.assert_allclose(frame["gain.y"].to_numpy()[1:], 0.5 * 0.1 * t[:-1], atol=1e-15)
    assert frame["gain.count"].tolist() == list(range(11))  # Integer output, exact
    assert frame["gain.flag"].tolist() == [k % 2 for k in range(11)]  # Boolean output as 0/1
    assert frame["plant.y"].abs().max() > 0  # the bicycle was steered by the third-party FMU
