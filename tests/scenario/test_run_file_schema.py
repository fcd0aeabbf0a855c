"""Run-file validation that needs no FMU: syntax, keys, types, controllers, sources, steps."""

import textwrap

import pytest

from cosim.errors import ConfigError
from cosim.scenario import parse_run_text
from cosim.system import build_system

GOOD = """\
name: t
time: {start: 0, stop: 1, step: 0.1}
participants:
  ctrl:
    controller: pi_speed
    parameters: {kp: 0.5}
  road:
    source:
      v_ref: {profile: step, times: [0, 0.5], values: [1, 2], unit: m/s}
      v: {profile: constant, value: 0.0, unit: m/s}
      theta: {profile: constant, value: 0.0, unit: rad}
connections:
  - {from: road.v_ref, to: ctrl.v_ref}
  - {from: road.v, to: ctrl.v}
  - {from: road.theta, to: ctrl.theta}
"""


def problems(text, file="scenarios/x.yaml"):
    with pytest.raises(ConfigError) as info:
        build_system(parse_run_text(textwrap.dedent(text), file))
    return [str(p) for p in info.value.problems]


def test_good_file_builds():
    system = build_system(parse_run_text(GOOD, "scenarios/x.yaml"))
    assert list(system.participants) == ["ctrl", "road"]
    assert system.decimation == {"ctrl": 1, "road": 1}
    assert "ctrl.u" in system.recorded


def test_yaml_syntax_error_names_file_and_line():
    found = problems("time: {start: 0\nparticipants: [\n")
    assert len(found) == 1
    assert found[0].startswith("scenarios/x.yaml:") and "YAML syntax error" in found[0]


def test_unknown_key_gets_a_did_you_mean_with_line():
    text = GOOD.replace("connections:", "conections:")
    found = problems(text)
    assert any(p.startswith("scenarios/x.yaml:12 conections: unknown key 'conections' (did you mean 'connections'?)")
               for p in found), found


def test_every_problem_is_listed_at_once():
    text = GOOD.replace("step: 0.1}", "step: -0.1}").replace("controller: pi_speed", "controller: pi_sped") \
               .replace("profile: step", "profile: stepp")
    found = problems(text)
    assert len(found) == 3, found
    assert any("time.step: must be > 0" in p for p in found)
    assert any("participants.ctrl.controller: no controller named 'pi_sped' (did you mean 'pi_speed'?)" in p
               for p in found)
    assert any(":9 participants.road.source.v_ref.profile: must be one of" in p and "did you mean 'step'" in p
               for p in found)


def test_missing_required_keys():
    found = problems("participants: {}\n")
    assert any("missing required key 'time'" in p for p in found)
    assert any("participants: expected a mapping" in p for p in found)


def test_yaml_tags_never_construct_python_objects(tmp_path):
    marker = tmp_path / "pwned"
    found = problems(f"time: !!python/object/apply:os.system ['touch {marker}']\nparticipants: {{}}\n")
    assert not marker.exists()
    assert "YAML" in found[0] or "could not determine a constructor" in found[0]


def test_unknown_controller_parameter_names_the_key():
    found = problems(GOOD.replace("{kp: 0.5}", "{kpp: 0.5}"))
    assert any(p.startswith("scenarios/x.yaml:6 participants.ctrl.parameters.kpp: unknown parameter 'kpp' (did you mean 'kp'?)")
               for p in found), found


def test_controller_parameter_of_wrong_type():
    found = problems(GOOD.replace("{kp: 0.5}", "{kp: fast}"))
    assert any("participants.ctrl.parameters.kp: parameter 'kp' must be a number" in p for p in found), found


def test_controller_sample_period_must_be_a_multiple_of_the_step():
    found = problems(GOOD.replace("{kp: 0.5}", "{kp: 0.5, sample_period: 0.15}"))
    assert any("sample_period 0.15 s is not a positive integer multiple" in p for p in found), found
    system = build_system(parse_run_text(GOOD.replace("{kp: 0.5}", "{kp: 0.5, sample_period: 0.3}"), "x.yaml"))
    assert system.decimation["ctrl"] == 3


def test_source_times_must_increase_and_match_values():
    found = problems(GOOD.replace("times: [0, 0.5], values: [1, 2]", "times: [0.5, 0], values: [1, 2, 3]"))
    assert any("v_ref.values: has 3 entries but times has 2" in p for p in found), found
    found = problems(GOOD.replace("times: [0, 0.5]", "times: [0.5, 0]"))
    assert any("v_ref.times: must not decrease (a repeated time is a step at that instant)" in p for p in found), found
    # a repeated time is a step (FMI Cross-Check rules), not an error
    stepped = build_system(parse_run_text(GOOD.replace("times: [0, 0.5], values: [1, 2]",
                                                       "times: [0, 0.5, 0.5], values: [1, 2, 3]"), "x.yaml"))
    profile = stepped.participants["road"].profiles["v_ref"]
    assert (profile(0.25), profile(0.5 - 1e-12), profile(0.5), profile(1.0)) == (1.0, 1.0, 3.0, 3.0)  # step: the last sample at 0.5 holds from 0.5 on


def test_csv_source_reports_missing_file_and_column(tmp_path):
    table = tmp_path / "road.csv"
    table.write_text("time,grade\n0,0\n10,0.1\n")
    text = GOOD.replace("theta: {profile: constant, value: 0.0, unit: rad}",
                        "theta: {profile: csv, file: road.csv, column: theta, unit: rad}")
    found = problems(text, str(tmp_path / "x.yaml"))
    assert any("has no column 'theta'" in p and "grade" in p for p in found), found
    system = build_system(parse_run_text(text.replace("column: theta", "column: grade"), str(tmp_path / "x.yaml")))
    assert system.participants["road"].profiles["theta"](5.0) == pytest.approx(0.05)
    found = problems(text, str(tmp_path / "sub" / "x.yaml"))
    assert any("CSV file not found" in p for p in found), found


def test_connection_to_unknown_input_has_did_you_mean_and_line():
    found = problems(GOOD.replace("to: ctrl.v_ref}", "to: ctrl.vref}"))
    assert "scenarios/x.yaml:13 connections[0].to: participant 'ctrl' has no input 'vref' (did you mean 'v_ref'?)" in found


def test_connection_with_wrong_causality():
    found = problems(GOOD.replace("{from: road.v, to: ctrl.v}", "{from: ctrl.v, to: road.v}"))
    assert any("connections[1].from: participant 'ctrl': 'v' is an input, not an output" in p for p in found), found
    assert any("connections[1].to: participant 'road': 'v' is an output, not an input" in p for p in found), found


def test_the_causality_and_type_of_a_variable_read_grammatically(zoo_fmus):
    """Issue 25 item 25: "'time' is a independent" and its family ("a Int32 signal", "a ssp")."""
    from cosim.errors import with_article

    assert [with_article(w) for w in ("independent", "input", "output", "parameter", "Int32", "UInt8",
                                      "Enumeration", "Float64", "FMU", "SSP", "unit", "controller")] == [
        "an independent", "an input", "an output", "a parameter", "an Int32", "a UInt8", "an Enumeration",
        "a Float64", "an FMU", "an SSP", "a unit", "a controller"]
    zoo = f"time: {{stop: 1, step: 0.1}}\nparticipants:\n  z: {{fmu: '{zoo_fmus['ZooTypes']}'}}\n  src:\n    source:\n"
    found = problems(zoo + "      e: {profile: step, times: [0], values: [1]}\nconnections:\n"
                           "  - {from: src.e, to: z.time}\n  - {from: z.real_out, to: z.steps0}\n")
    assert any("participant 'z': 'time' is the independent variable, not an input" in p for p in found), found
    assert any("participant 'z': 'steps0' is a parameter, not an input" in p for p in found), found
    found = problems(zoo + "      e: {profile: piecewise_linear, type: Int32, times: [0, 1], values: [1, 2]}\n")
    assert any("an Int32 signal holds its values: use profile 'step'" in p for p in found), found


def test_input_driven_twice():
    found = problems(GOOD + "  - {from: road.v_ref, to: ctrl.v}\n")
    assert any("connections[3].to: input ctrl.v is already driven by connections[1]" in p for p in found), found


def test_unit_mismatch_and_declared_conversion():
    text = GOOD.replace("value: 0.0, unit: rad}", "value: 0.0, unit: deg}")
    found = problems(text)
    assert any("connections[2]: unit mismatch: road.theta is [deg] but ctrl.theta expects [rad]; "
               "add 'convert: auto'" in p for p in found), found
    fixed = text.replace("{from: road.theta, to: ctrl.theta}", "{from: road.theta, to: ctrl.theta, convert: auto}")
    system = build_system(parse_run_text(fixed, "x.yaml"))
    assert system.connections[2].scale == pytest.approx(3.141592653589793 / 180)


def test_record_of_unknown_output():
    found = problems(GOOD + "record: [ctrl.uu, road.v_ref]\n")
    assert any("record[0]: participant 'ctrl' has no output 'uu' (did you mean 'u'?)" in p for p in found), found


def test_set_values_are_read_as_a_run_file_reads_them(built_fmus, tmp_path):
    # One parser for every --set (run/check/export-ssp and export-controller): YAML 1.2 floats.
    import pandas as pd

    from cosim.cli import main
    from cosim.export.controller_fmu import parse_assignments
    from cosim.system import parse_override

    texts = ["2e3", "-1E-3", "1.5", "7", "true", "fixed", "[1, 2e2]", "-.inf", "null", ""]
    expected = [2000.0, -0.001, 1.5, 7, True, "fixed", [1, 200.0], float("-inf"), None, ""]
    assert [parse_override(f"p.x={t}")[2] for t in texts] == expected
    assert list(parse_assignments([f"x{i}={t}" for i, t in enumerate(texts)]).values()) == expected
    assert type(parse_override("p.x=[1, 2]")[2]) is list  # plain values, not the loader's LineList
    with pytest.raises(ValueError, match="the value must be a scalar or a list"):
        parse_override("p.x={a: 1}")
    with pytest.raises(ConfigError, match="cannot read the value '\\[1'"):
        parse_assignments(["x=[1"])

    run_file = tmp_path / "r.yaml"
    run_file.write_text(f'time: {{stop: 1.0, step: 0.1}}\nparticipants:\n  plant: {{fmu: "{built_fmus["VehicleLongitudinal"]}", '
                        f'parameters: {{m: 2e3, v0: 5.0}}}}\n')
    assert main(["run", str(run_file), "--out", str(tmp_path / "a"), "-q"]) == 0
    plain = run_file.read_text().replace("m: 2e3", "m: 1500.0")
    run_file.write_text(plain)
    assert main(["run", str(run_file), "--out", str(tmp_path / "b"), "-q", "--set", "plant.m=2e3"]) == 0
    a, b = (pd.read_csv(tmp_path / d / "results.csv") for d in "ab")
    pd.testing.assert_frame_equal(a, b)
