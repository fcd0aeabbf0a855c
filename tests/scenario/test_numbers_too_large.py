"""A number no type can hold, in every place a number is read (issue 25 item 17).

A 401-digit integer once passed ``cosim check --static``, made ``cosim check`` raise OverflowError
and ``cosim run`` fail naming no parameter. Now every document refuses such a literal at its line
(the YAML loader: run files, suites, ``--set``), a Float start value from the Python API or an
SSP is refused naming the variable, and an integer start value is refused against its type's range.
"""

from __future__ import annotations

import textwrap
import zipfile

import cosim_process
import pytest
from pi_suite import base_run, suite_file
from project import SCENARIOS
from ssp_tools import rewrite

from cosim.cli import main
from cosim.errors import ConfigError
from cosim.participants.fmu_archive import read_fmu_info
from cosim.participants.start_values import start_value_problems
from cosim.scenario import parse_run_text
from cosim.system import apply_overrides, build_system

DEMO = SCENARIOS / "demo_pi_speed.yaml"
HUGE = "1" + "0" * 400
TOO_LARGE = "is too large for a number (a double holds at most about 1.8e308)"


def problems_of(capsys, *argv) -> str:
    assert main(list(argv)) == 1
    err = capsys.readouterr().err
    assert "Traceback" not in err and "OverflowError" not in err, err
    return err


@pytest.mark.parametrize("value", [HUGE, f"-{HUGE}", "1e400", "9" * 5000])
def test_a_float_parameter_beyond_a_double_is_one_line_in_every_command(capsys, tmp_path, value):
    for command in (["check", "--static"], ["check"], ["run", "--out", str(tmp_path / "o"), "-q"]):
        err = problems_of(capsys, *command[:1], str(DEMO), *command[1:], "--set", f"plant.m={value}")
        assert "--set: plant.m: cannot read the value" in err and TOO_LARGE in err, err
        assert len(err.splitlines()) == 2 and len(err) < 400  # the number is not printed whole


def test_the_issues_run_in_a_process_names_the_parameter(tmp_path):
    result = cosim_process.run("run", str(DEMO), "--set", f"plant.m={HUGE}", "--out", str(tmp_path / "o"))
    assert result.returncode == 1 and "Traceback" not in result.stderr
    assert "plant.m: cannot read the value '10000000000000000000... (401 characters)'" in result.stderr


@pytest.mark.parametrize("key, value", [("parameters: {m: %s}", HUGE), ("parameters: {m: %s}", "1.0e400"),
                                        ("parameters: {v0: %s}", f"-{HUGE}")])
def test_a_run_files_number_beyond_a_double_is_refused_at_its_line(built_fmus, tmp_path, capsys, key, value):
    path = tmp_path / "run.yaml"
    path.write_text(textwrap.dedent(f"""\
        time: {{stop: 1, step: 0.1}}
        participants:
          plant:
            fmu: "{built_fmus['VehicleLongitudinal']}"
            {key % value}
        """))
    for command in (["check", "--static"], ["check"]):
        err = problems_of(capsys, *command, str(path))
        assert f"{path}:5: " in err and TOO_LARGE in err, err


@pytest.mark.parametrize("where, text", [
    ("a source's constant", "s: {profile: constant, value: %s, unit: '1'}"),
    ("a source's breakpoints", "s: {profile: piecewise_linear, times: [0, 1], values: [0, %s], unit: '1'}"),
])
def test_other_numbers_of_a_run_file_too(built_fmus, tmp_path, capsys, where, text):
    path = tmp_path / "run.yaml"
    path.write_text(textwrap.dedent(f"""\
        time: {{stop: 1, step: 0.1}}
        participants:
          plant: {{fmu: "{built_fmus['VehicleLongitudinal']}"}}
          road:
            source:
              {text % HUGE}
        connections:
          - {{from: road.s, to: plant.s}}
        """))
    err = problems_of(capsys, "check", "--static", str(path))
    assert f"{path}:6: " in err and TOO_LARGE in err, (where, err)
    path.write_text(path.read_text().replace("stop: 1,", f"stop: {HUGE},"))
    assert f"{path}:1: " in problems_of(capsys, "check", "--static", str(path))


def test_integer_parameters_beyond_their_type_are_named_with_the_range(zoo_fmus, tmp_path, capsys):
    for fmu, name, kind in (("ZooTypes", "steps0", "Int32"), ("ZooTypes-fmi3", "count0", "Int64")):
        path = tmp_path / f"{fmu}.yaml"
        path.write_text(f"time: {{stop: 1, step: 0.1}}\nparticipants:\n  z: {{fmu: \"{zoo_fmus[fmu]}\"}}\n")
        err = problems_of(capsys, "check", "--static", str(path), "--set", f"z.{name}=1{'0' * 30}")
        assert (f"--set z.{name}: {fmu}.fmu: '{name}' is {kind}; 100000... (31 digits) is out of the range of "
                f"{kind}") in err, err


def test_a_python_api_value_beyond_a_double_is_refused_naming_the_variable(built_fmus, zoo_fmus):
    info = read_fmu_info(built_fmus["VehicleLongitudinal"])
    assert start_value_problems(info, {"m": 10**400}) == {
        "m": "'m' is Float64; 100000... (401 digits) is too large for Float64 (at most about 1.8e308)"}
    fmi3 = read_fmu_info(zoo_fmus["ZooTypes-fmi3"])
    assert "out of the range of Float32" in start_value_problems(fmi3, {"f32_in": 1e39})["f32_in"]
    spec = parse_run_text(DEMO.read_text(), str(DEMO))
    with pytest.raises(ConfigError, match=r"plant.m: VehicleLongitudinal.fmu: 'm' is Float64; 100000\.\.\. \(401"):
        build_system(apply_overrides(spec, {"plant": {"m": 10**400}}, source="api"))


def test_a_suite_value_beyond_a_double_is_refused_at_its_line(built_fmus, tmp_path, capsys):
    base_run(tmp_path, built_fmus["VehicleLongitudinal"], stop=1.0)
    for axis in (f"mass: {{parameter: plant.m, values: [1500, {HUGE}]}}",
                 f"mass: {{parameter: plant.m, range: {{start: 1, stop: {HUGE}, num: 3}}}}"):
        suite = suite_file(tmp_path, axis + "\n", "- {name: moves, expr: \"final(plant.v) > 0\"}\n")
        err = problems_of(capsys, "check", str(suite))
        assert f"{suite}:4: " in err and TOO_LARGE in err, err


@pytest.fixture(scope="module")
def demo_ssp(tmp_path_factory):
    out = tmp_path_factory.mktemp("ssp") / "demo.ssp"
    assert main(["export-ssp", str(DEMO), str(out)]) == 0
    return out


@pytest.mark.parametrize("literal, message", [
    (HUGE, "invalid ssv:Real value '10000000000000000000... (401 characters)': too large for a double"),
    ("1e400", "invalid ssv:Real value '1e400': too large for a double"),
])
def test_an_ssv_real_beyond_a_double_is_refused_not_read_as_inf(demo_ssp, tmp_path, capsys, literal, message):
    ssv = zipfile.ZipFile(demo_ssp).read("resources/plant.ssv").decode()
    broken = rewrite(demo_ssp, tmp_path / "big.ssp",
                     replace={"resources/plant.ssv": ssv.replace('"1500.0"', f'"{literal}"').encode()})
    for command in (["check", "--static"], ["check"]):
        err = problems_of(capsys, *command, str(broken))
        assert "big.ssp!resources/plant.ssv:5" in err and "parameter 'm': " + message in err, err
    infinite = rewrite(demo_ssp, tmp_path / "inf.ssp",  # INF is the infinite value: read as inf
                       replace={"resources/plant.ssv": ssv.replace('"1500.0"', '"INF"').encode()})
    assert main(["check", "--static", str(infinite)]) == 0


def test_an_ssv_integer_of_thousands_of_digits_is_refused(demo_ssp, tmp_path, capsys):
    ssv = zipfile.ZipFile(demo_ssp).read("resources/plant.ssv").decode()
    broken = rewrite(demo_ssp, tmp_path / "big.ssp", replace={"resources/plant.ssv": ssv.replace(
        '<ssv:Real value="1500.0"/>', f'<ssv:Integer value="{"9" * 5000}"/>').encode()})
    err = problems_of(capsys, "check", "--static", str(broken))
    assert "invalid ssv:Integer value '99999999999999999999... (5000 characters)': 5000 digits" in err, err
