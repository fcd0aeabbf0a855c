"""Hostile but realistic input: each gets one clear line before anything runs (issue 12)."""

from __future__ import annotations

import re
import resource
import textwrap
import time
import zipfile

import pytest
from project import SCENARIOS

from cosim.cli import main
from cosim.documents.loader import MAX_BYTES, MAX_NODES, parse_yaml
from cosim.errors import ConfigError
from cosim.validate import load_suite

BOMB = "\n".join(
    ['a: &a ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    + [f"{b}: &{b} [{', '.join([f'*{a}'] * 9)}]" for a, b in zip("abcdefgh", "bcdefghi")])


def problems_of(capsys, *argv) -> str:
    assert main(list(argv)) == 1
    return capsys.readouterr().err


def test_an_alias_bomb_in_a_suite_set_value_is_refused_without_expanding_it(built_fmus, tmp_path):
    (tmp_path / "base.yaml").write_text(f"time: {{stop: 1, step: 0.1}}\nparticipants:\n"
                                        f"  plant: {{fmu: '{built_fmus['VehicleLongitudinal']}'}}\n")
    suite = tmp_path / "suite.yaml"
    suite.write_text(BOMB + "\nname: s\nbase: base.yaml\nmatrix:\n  x:\n    - {label: a, set: {plant.m: *i}}\n"
                     "criteria: ['final(plant.v) > 0']\n")
    assert len(suite.read_bytes()) < 1024  # 1 KB that would expand to 9^9 = 387 million strings
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    started = time.monotonic()
    with pytest.raises(ConfigError, match=f"expands to more than {MAX_NODES:,} nodes"):
        load_suite(suite)
    assert time.monotonic() - started < 5
    assert resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before < 200_000  # kB: no expansion happened


@pytest.mark.parametrize("text, message", [
    ("a: &a [*a]\n", "a recursive alias"),
    ("a: " + "[" * 200 + "]" * 200 + "\n", "nest"),
    ("x: 1\n" * 10, "duplicate key"),
])
def test_recursive_deep_and_duplicate_documents_are_one_problem(text, message):
    with pytest.raises(ConfigError, match=message) as info:
        parse_yaml(text, "doc.yaml")
    assert len(info.value.problems) == 1


def test_documents_larger_than_the_bound_are_refused(tmp_path):
    big = tmp_path / "big.yaml"
    big.write_text("# " + "x" * MAX_BYTES + "\n")
    assert main(["check", str(big)]) == 1


def test_the_problem_list_is_capped_with_the_count_of_the_rest(built_fmus, tmp_path, capsys):
    connections = "\n".join(f"  - {{from: plant.v, to: plant.nothing{i}}}" for i in range(60))
    path = tmp_path / "many.yaml"
    path.write_text(f"time: {{stop: 1, step: 0.1}}\nparticipants:\n  plant: {{fmu: '{built_fmus['VehicleLongitudinal']}'}}\n"
                    f"connections:\n{connections}\n")
    err = problems_of(capsys, "check", str(path))
    assert "60 problems found" in err and "  ... and 10 more" in err
    assert err.count("has no input 'nothing") == 50


def test_runs_and_suites_out_of_proportion_need_confirming(built_fmus, tmp_path, capsys):
    path = tmp_path / "long.yaml"
    path.write_text(f"time: {{stop: 1.0e9, step: 1.0e-4}}\nparticipants:\n  plant: {{fmu: '{built_fmus['VehicleLongitudinal']}'}}\n")
    assert "1e+13 communication steps" in problems_of(capsys, "check", str(path))
    path.write_text(path.read_text() + "confirm_large: true\n")
    assert main(["check", str(path), "--static"]) == 0
    (tmp_path / "base.yaml").write_text(f"time: {{stop: 1, step: 0.1}}\nparticipants:\n"
                                        f"  plant: {{fmu: '{built_fmus['VehicleLongitudinal']}'}}\n")
    suite = tmp_path / "suite.yaml"
    suite.write_text("name: s\nbase: base.yaml\nmatrix:\n  m: {parameter: plant.m, range: {start: 1, stop: 2, num: 1000}}\n"
                     "  c: {parameter: plant.Cd, range: {start: 0.2, stop: 0.4, num: 1000}}\ncriteria: ['final(plant.v) > 0']\n")
    started = time.monotonic()
    with pytest.raises(ConfigError, match="the matrix expands to 1,000,000 runs, out of proportion"):
        load_suite(suite)
    suite.write_text(suite.read_text().replace("num: 1000}}\n  c", "num: 1000000000}}\n  c"))
    with pytest.raises(ConfigError, match="1,000,000,000 values on one axis"):
        load_suite(suite)
    assert time.monotonic() - started < 5  # counted, never expanded


def test_integers_are_checked_against_their_fmi_type(capsys):
    lane_change = str(SCENARIOS / "paper2_lane_change_1ms.yaml")
    err = problems_of(capsys, "check", lane_change, "--set", "actuator.microsteps=4294967304")
    assert "'microsteps' is Int32; 4294967304 is out of the range of Int32 (-2147483648 .. 2147483647)" in err
    err = problems_of(capsys, "check", lane_change, "--set", "actuator.microsteps=2147483648")
    assert "2147483648 is out of the range of Int32" in err and "-2147483648 is out" not in err


@pytest.mark.parametrize("value, message", [
    (".nan", "'m' cannot be NaN"),
    ("-5", "'m' = -5 is below its minimum 0.0 (modelDescription.xml)"),
])
def test_parameter_values_the_model_description_forbids_are_refused_by_check(capsys, value, message):
    err = problems_of(capsys, "check", str(SCENARIOS / "demo_pi_speed.yaml"), "--set", f"plant.m={value}")
    assert f"--set plant.m: VehicleLongitudinal.fmu: {message}" in err


@pytest.mark.parametrize("factor", [".nan", ".inf", "-.inf"])
def test_non_finite_connection_factors_are_refused(built_fmus, tmp_path, capsys, factor):
    path = tmp_path / "scale.yaml"
    path.write_text(f"time: {{stop: 1, step: 0.1}}\nparticipants:\n  a: {{fmu: '{built_fmus['VehicleLongitudinal']}'}}\n"
                    f"  b: {{fmu: '{built_fmus['VehicleLongitudinal']}'}}\nconnections:\n"
                    f"  - {{from: a.v, to: b.u, scale: {factor}, offset: {factor}}}\n")
    err = problems_of(capsys, "check", str(path))
    assert "connections[0].scale: must be a finite number" in err and "connections[0].offset: must be" in err


def test_an_input_that_a_connection_overflows_stops_the_run_before_the_fmu_sees_it(built_fmus, tmp_path, capsys):
    path = tmp_path / "overflow.yaml"
    path.write_text(f"time: {{stop: 1, step: 0.1}}\nparticipants:\n"
                    f"  a: {{fmu: '{built_fmus['VehicleLongitudinal']}', parameters: {{v0: 10}}}}\n"
                    f"  b: {{fmu: '{built_fmus['VehicleLongitudinal']}'}}\nconnections:\n"
                    f"  - {{from: a.v, to: b.u, scale: 1.0e308}}\nrecord: [a.v]\n")
    err = problems_of(capsys, "run", str(path), "--out", str(tmp_path / "out"), "-q")
    assert "participant 'b': input 'u' would be set to inf at t = 0 s" in err


def test_set_problems_are_named_by_their_argument_and_all_listed_at_once(built_fmus, tmp_path, capsys):
    demo = SCENARIOS / "demo_pi_speed.yaml"
    err = problems_of(capsys, "check", str(demo), "--set", "ctrl.kpp=1", "--set", "plant.delta=2",
                      "--set", "plant.u=1")
    assert "--set ctrl.kpp: unknown parameter 'kpp' (did you mean 'kp'?)" in err
    assert "--set plant.delta: VehicleLongitudinal.fmu has no variable 'delta'" in err
    assert "--set plant.u: input 'u' of 'plant' is driven by ctrl.u: a value set here would be overwritten" in err
    assert "demo_pi_speed.yaml:" not in err  # no line of the run file is blamed
    # A bad parameter no longer hides the file's connection and record problems.
    path = tmp_path / "several.yaml"
    path.write_text(textwrap.dedent(f"""\
        time: {{stop: 1, step: 0.1}}
        participants:
          plant: {{fmu: '{built_fmus['VehicleLongitudinal']}', parameters: {{mass: 1}}}}
          ctrl: {{controller: pi_speed, parameters: {{kpp: 1}}}}
        connections:
          - {{from: plant.vv, to: ctrl.v}}
        record: [ctrl.uu]
        """))
    err = problems_of(capsys, "check", str(path))
    assert "4 problems found" in err
    for text in ("has no variable 'mass'", "unknown parameter 'kpp'", "has no output 'vv'", "has no output 'uu'"):
        assert text in err


def test_yaml_1_2_floats_everywhere(built_fmus, tmp_path):
    path = tmp_path / "floats.yaml"
    path.write_text(f"time: {{stop: 6.0e1, step: 1.5e-1}}\nparticipants:\n"
                    f"  plant: {{fmu: '{built_fmus['VehicleLongitudinal']}', parameters: {{m: 1.5e3}}}}\n")
    assert main(["check", str(path)]) == 0
    assert parse_yaml("x: 1.0e12", "x")["x"] == 1e12


def _patched(source, target, edit):
    with zipfile.ZipFile(source) as a, zipfile.ZipFile(target, "w") as b:
        for item in a.infolist():
            data = edit(item.filename, a.read(item))
            if data is not None:
                b.writestr(item, data)
    return target


@pytest.mark.parametrize("case, message", [
    ("token", "instantiation token \"{00000000-0000-0000-0000-000000000000}\" does not match"),
    ("no binary", "no co-simulation binary for this platform: binaries/linux64/VehicleLongitudinal.so is missing"),
    ("no identifier", "its co-simulation element has no modelIdentifier"),
    ("escape", "entry '../x.txt' contains '..'"),
])
def test_check_refuses_what_run_refuses_before_step_0(built_fmus, tmp_path, capsys, case, message):
    source = built_fmus["VehicleLongitudinal"]

    def edit(name, data):
        if case == "token" and name == "modelDescription.xml":
            return re.sub(rb'guid="[^"]+"', b'guid="{00000000-0000-0000-0000-000000000000}"', data)
        if case == "no binary" and name.startswith("binaries/"):
            return None
        if case == "no identifier" and name == "modelDescription.xml":
            return data.replace(b'modelIdentifier="VehicleLongitudinal"', b"")
        return data

    fmu = _patched(source, tmp_path / "p.fmu", edit)
    if case == "escape":
        with zipfile.ZipFile(fmu, "a") as archive:
            archive.writestr("../x.txt", "x")
    path = tmp_path / "p.yaml"
    path.write_text(f"time: {{stop: 1, step: 0.1}}\nparticipants:\n  p: {{fmu: '{fmu}'}}\n")
    check = problems_of(capsys, "check", str(path))
    assert message in check and "Traceback" not in check and "NoneType" not in check
    assert message in problems_of(capsys, "run", str(path), "--out", str(tmp_path / "out"), "-q")


@pytest.mark.parametrize("axis, message", [
    ("{parameter: plant.m, random: {low: 1, high: 2, samples: 2, seed: -1}}", "seed: expected an integer >= 0, got -1"),
    ("{parameter: plant.m, random: {low: .inf, high: 2, samples: 2, seed: 1}}", "needs finite low < high"),
    ("{parameter: plant.m, random: {low: 1, high: 2, samples: 0, seed: 1}}", "samples: expected an integer >= 1"),
])
def test_random_axes_with_impossible_settings_are_one_problem(built_fmus, tmp_path, axis, message):
    """Found by the fuzz suite (tests/fuzz): numpy raised ValueError / OverflowError here."""
    (tmp_path / "base.yaml").write_text(f"time: {{stop: 1, step: 0.1}}\nparticipants:\n"
                                        f"  plant: {{fmu: '{built_fmus['VehicleLongitudinal']}'}}\n")
    suite = tmp_path / "suite.yaml"
    suite.write_text(f"name: s\nbase: base.yaml\nmatrix:\n  m: {axis}\ncriteria: ['final(plant.v) > 0']\n")
    with pytest.raises(ConfigError, match=re.escape(message)):
        load_suite(suite)
