"""The example suites of scenarios/ and the one-line plant swaps they rely on."""

import difflib

import pytest
from project import SCENARIOS

from cosim.cli import main
from cosim.scenario import parse_run_text
from cosim.system import build_system
from cosim.validate import check_suite, load_suite

SWAPS = [
    ("paper1_adaptive.yaml", "VehicleLongitudinal.fmu", "VehicleLongitudinalWheel.fmu"),
    ("paper2_lane_change_1ms.yaml", "BicycleLateral.fmu", "BicycleNonlinear.fmu"),
]


@pytest.mark.parametrize("run_file,simple,twin", SWAPS, ids=[s[0] for s in SWAPS])
def test_swapping_a_plant_for_its_twin_is_one_line_and_passes_the_interface_check(built_fmus, run_file, simple, twin):
    path = SCENARIOS / run_file
    text = path.read_text()
    swapped = text.replace(f"/{simple}", f"/{twin}")
    changed = [line for line in difflib.unified_diff(text.splitlines(), swapped.splitlines(), lineterm="", n=0)
               if line[:1] in "+-" and not line.startswith(("+++", "---"))]
    assert len(changed) == 2, changed  # one line out, one line in
    system = build_system(parse_run_text(swapped, str(path)))  # role check included
    assert system.fmus["plant"].model_name == twin.removesuffix(".fmu")


@pytest.mark.parametrize("name", ["validate_longitudinal", "validate_lateral"])
def test_example_suites_have_at_least_50_runs_and_check_clean(built_fmus, name):
    suite = load_suite(SCENARIOS / f"{name}.yaml")
    assert len(suite.runs) >= 50
    assert len({r.digest for r in suite.runs}) == len(suite.runs)
    check_suite(suite)  # every run builds; every criterion's signals are recorded


def test_longitudinal_suite_passes_on_every_plant(built_fmus, tmp_path):
    assert main(["validate", str(SCENARIOS / "validate_longitudinal.yaml"), "--out", str(tmp_path), "-q"]) == 0
    assert "**PASSED**" in (tmp_path / "summary.md").read_text()


def test_lateral_suite_passes_on_every_plant_with_the_adaptive_mpc(built_fmus, tmp_path):
    """The adaptive lateral MPC passes all 50 runs (the fixed-model one fails 5: docs/validation.md)."""
    assert main(["validate", str(SCENARIOS / "validate_lateral.yaml"), "--out", str(tmp_path), "-q"]) == 0
    assert "**PASSED**" in (tmp_path / "summary.md").read_text()
