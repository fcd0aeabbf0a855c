"""The kinds of YAML document (run, suite, comparison, plant definition): `cosim check` checks
each, and a command given another kind names the command that reads it."""

import textwrap

import pytest
from project import ROOT, SCENARIOS

from cosim.cli import main

KIND_FILES = {
    "run": SCENARIOS / "demo_pi_speed.yaml",
    "suite": SCENARIOS / "validate_longitudinal.yaml",
    "comparison": SCENARIOS / "paper1_compare.yaml",
    "plant": ROOT / "fmus" / "VehicleLongitudinal" / "model.yaml",
}
COMMANDS = {"run": ["run"], "suite": ["validate"], "comparison": ["compare"]}


@pytest.mark.parametrize("kind, expected", [
    ("run", "ok (3 participants, 6 connections"),
    ("suite", "ok (suite 'validate_longitudinal': 60 runs built, 7 criteria checked"),
    ("comparison", "ok (comparison 'paper1': 9 runs built, reference 'adaptive')"),
    ("plant", "ok (plant definition 'VehicleLongitudinal': "),
])
def test_check_checks_every_kind(built_fmus, capsys, kind, expected):
    assert main(["check", str(KIND_FILES[kind]), "--static"]) == 0
    assert expected in capsys.readouterr().out


def test_check_finds_a_problem_in_a_suite_and_in_an_ssp(built_fmus, tmp_path, capsys):
    suite = tmp_path / "suite.yaml"
    suite.write_text(f"kind: suite\nbase: {SCENARIOS / 'demo_pi_speed.yaml'}\n"
                     "matrix: {mass: {parameter: plant.mass, values: [1]}}\ncriteria: ['max(plant.v) < 99']\n")
    assert main(["check", str(suite), "--static"]) == 1
    assert "run 'mass=1': set: plant.mass: " in capsys.readouterr().err
    ssp = tmp_path / "demo.ssp"
    assert main(["export-ssp", str(KIND_FILES["run"]), str(ssp)]) == 0
    capsys.readouterr()
    assert main(["check", str(ssp), "--static"]) == 0
    assert "ok (3 participants" in capsys.readouterr().out


@pytest.mark.parametrize("kind", ["run", "suite", "comparison", "plant"])
@pytest.mark.parametrize("command", ["run", "validate", "compare"])
def test_a_command_given_another_kind_names_the_right_one(capsys, tmp_path, kind, command):
    if COMMANDS.get(kind) == [command]:
        return  # the right command: not this test's case
    args = [command, str(KIND_FILES[kind]), "--out", str(tmp_path / "out")]
    assert main(args) == 1
    err = capsys.readouterr().err
    right = {"run": "cosim run", "suite": "cosim validate", "comparison": "cosim compare",
             "plant": "cosim build-fmus VehicleLongitudinal"}[kind]
    assert f"use '{right}" in err, err
    assert not (tmp_path / "out").exists()


def test_kind_is_optional_where_the_shape_is_unambiguous_and_checked_where_given(built_fmus, tmp_path, capsys):
    text = (SCENARIOS / "demo_pi_speed.yaml").read_text().replace("kind: run\n", "")
    assert "kind:" not in text
    legacy = SCENARIOS / ".legacy_demo.yaml"  # beside the original: its relative FMU paths hold
    legacy.write_text(text)
    try:
        assert main(["check", str(legacy), "--static"]) == 0
    finally:
        legacy.unlink()
    bad = tmp_path / "bad.yaml"
    bad.write_text(textwrap.dedent("""\
        kind: rnu
        time: {stop: 1, step: 0.1}
        participants: {}
        """))
    assert main(["run", str(bad)]) == 1
    assert "bad.yaml:1 kind: unknown kind 'rnu'; expected one of run, suite, comparison" in capsys.readouterr().err
    other = tmp_path / "other.yaml"
    other.write_text("colour: blue\n")
    assert main(["check", str(other)]) == 1  # no kind recognisable: read as a run file, which says what it misses
    err = capsys.readouterr().err
    assert "missing required key 'time'" in err and "unknown key 'colour'" in err


def test_every_example_says_its_kind():
    import yaml

    for path in SCENARIOS.glob("*.yaml"):
        assert yaml.safe_load(path.read_text())["kind"] in ("run", "suite", "comparison"), path.name
