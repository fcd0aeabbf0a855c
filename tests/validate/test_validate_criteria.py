"""The criteria language: parsing (never eval), every aggregate, windows and error messages."""

import math

import numpy as np
import pandas as pd
import pytest

from cosim.validate.criteria import CriterionError, evaluate, parse_criterion, resolve_signal

T = np.round(np.arange(0.0, 10.0 + 1e-9, 0.1), 10)
FRAME = pd.DataFrame({
    "time": T,
    "plant.v": 20.0 - 5.0 * np.exp(-T) * np.cos(2 * T),  # an underdamped approach to 20
    "mpc.v_ref": np.full(T.shape, 20.0),
    "mpc.u": np.sin(T),
    "obstacle.clearance": 3.0 - np.abs(T - 5.0),
})


def value(text, **window):
    return evaluate(parse_criterion(text, **window), FRAME).value


def test_aggregates_match_independent_numpy():
    e = FRAME["plant.v"] - FRAME["mpc.v_ref"]
    assert value("max(abs(plant.v - mpc.v_ref)) < 1") == pytest.approx(np.max(np.abs(e)))
    assert value("min(plant.v) > 0") == pytest.approx(FRAME["plant.v"].min())
    assert value("rms(plant.v - mpc.v_ref) < 1") == pytest.approx(np.sqrt(np.mean(e**2)))
    assert value("mean(mpc.u) < 1") == pytest.approx(FRAME["mpc.u"].mean())
    assert value("final(plant.v) > 0") == pytest.approx(FRAME["plant.v"].iloc[-1])
    assert value("min_clearance(obstacle.clearance) > 0") == pytest.approx(-2.0)
    assert value("time_above(mpc.u, bound=0.5) < 10") == pytest.approx(0.1 * np.sum(np.sin(T[:-1]) > 0.5))
    # arithmetic, precedence and unary minus
    assert value("max(2 * mpc.u + 1) < 9") == pytest.approx(np.max(2 * np.sin(T) + 1))
    assert value("max(-(mpc.u - 1) / 2) < 9") == pytest.approx(np.max(-(np.sin(T) - 1) / 2))


def test_settling_time_and_overshoot():
    v = FRAME["plant.v"].to_numpy()
    outside = np.abs(v - 20.0) > 0.1
    expected = T[np.flatnonzero(outside)[-1] + 1]
    assert value("settling_time(plant.v, target=20, band=0.1) < 10") == pytest.approx(expected)
    assert value("settling_time(plant.v, 20, 0.1) < 10") == pytest.approx(expected)  # positional
    assert value("settling_time(plant.v, target=20, band=1e-9) < 10") == math.inf  # never settles
    assert value("overshoot(plant.v, target=20) < 1") == pytest.approx(np.max(v) - 20.0)
    assert value("overshoot(mpc.v_ref, target=20) < 1") == 0.0


def test_window_after_and_before():
    assert value("max(mpc.u) < 2", after=5.0) == pytest.approx(np.max(np.sin(T[T >= 5.0])))
    assert value("max(mpc.u) < 2", after=2.0, before=3.0) == pytest.approx(np.max(np.sin(T[(T >= 2) & (T <= 3)])))
    # settling time counts from the window start
    assert value("settling_time(mpc.v_ref, target=20, band=0.1) < 1", after=4.0) == 0.0


def test_window_last_is_the_final_seconds_of_the_run():
    assert value("max(mpc.u) < 2", last=3.0) == pytest.approx(np.max(np.sin(T[T >= 7.0 - 1e-9])))
    short = FRAME[FRAME["time"] <= 4.0]  # a run that ended early: its own last 3 s
    assert evaluate(parse_criterion("min(mpc.u) < 2", last=3.0), short).value == pytest.approx(
        np.min(np.sin(T[(T >= 1.0 - 1e-9) & (T <= 4.0)])))
    assert "over the last 3 s" in evaluate(parse_criterion("max(mpc.u) < 2", last=3.0), FRAME).message()
    with pytest.raises(CriterionError, match="given twice"):
        parse_criterion("max(mpc.u) < 2", after=1.0, last=3.0)
    with pytest.raises(CriterionError, match="last = 0"):
        parse_criterion("max(mpc.u) < 2", last=0.0)


def test_comparisons_decide_the_verdict():
    assert evaluate(parse_criterion("final(mpc.v_ref) <= 20"), FRAME).passed
    assert not evaluate(parse_criterion("final(mpc.v_ref) < 20"), FRAME).passed
    assert evaluate(parse_criterion("final(mpc.v_ref) >= 20"), FRAME).passed
    assert evaluate(parse_criterion("min(mpc.u) > -1.5"), FRAME).passed


def test_bare_names_resolve_when_unique():
    assert value("max(abs(v - v_ref)) < 1") == value("max(abs(plant.v - mpc.v_ref)) < 1")
    with pytest.raises(CriterionError, match="ambiguous: a.x, b.x"):
        resolve_signal("x", ["time", "a.x", "b.x"])
    with pytest.raises(CriterionError, match="no recorded signal 'speed'"):
        value("max(speed) < 1")


@pytest.mark.parametrize("text,message", [
    ("max(v) <", "expected number but found the end"),
    ("max(v)", "expected a comparison"),
    ("foo(v) < 1", "a criterion starts with one of max, min"),
    ("max(max(v)) < 1", "aggregates cannot be nested"),
    ("settling_time(v, target=1) < 2", "settling_time() needs band"),
    ("settling_time(v, target=1, width=2) < 2", "has no parameter 'width'"),
    ("max(v $ 2) < 1", "unexpected character '$' at position 7"),
    ("max(v) < 1 2", "expected the end of the criterion"),
    ("__import__('os').system('true') < 1", "unexpected character \"'\" at position 12"),
    ("exec(v) < 1", "a criterion starts with one of"),
])
def test_bad_criteria_are_rejected_with_the_reason(text, message):
    with pytest.raises(CriterionError) as info:
        parse_criterion(text)
    assert message in str(info.value)


# -- bounds: deep nesting is refused by name, long flat chains are read in one pass (issue 25 item 18)


@pytest.mark.parametrize("kind, text", [
    ("500 nested parentheses", "max(" + "(" * 500 + "mpc.u" + ")" * 500 + ") < 1"),
    ("2000 unary minus signs", "max(" + "-" * 2000 + "mpc.u) < 1"),
    ("500 nested abs()", "max(" + "abs(" * 500 + "mpc.u" + ")" * 500 + ") < 1"),
    ("a mix one level too deep", "max(" + "-(abs(" * 17 + "mpc.u" + "))" * 17 + ") < 1"),
])
def test_a_criterion_nested_beyond_the_bound_is_one_criterion_error(kind, text):
    from cosim.validate.criteria import MAX_NESTING

    with pytest.raises(CriterionError) as info:
        parse_criterion(text)
    message = str(info.value)
    assert f"nests deeper than {MAX_NESTING} levels of parentheses, abs() and unary minus signs" in message
    assert len(message) < 300  # the criterion is quoted by its start and end
    at_the_bound = "max(" + "(" * (MAX_NESTING - 1) + "-mpc.u" + ")" * (MAX_NESTING - 1) + ") < 2"
    assert value(at_the_bound) == pytest.approx(np.max(-np.sin(T)))


def test_long_flat_chains_are_evaluated_left_to_right():
    chain = " + ".join(["mpc.u"] * 3000)  # 3000 terms: a RecursionError before
    assert value(f"max({chain}) < 1") == pytest.approx(np.max(3000 * np.sin(T)))
    assert value("max(" + " - ".join(["mpc.u"] * 3000) + ") < 1") == pytest.approx(np.max(-2998 * np.sin(T)))
    assert value("max(mpc.v_ref" + " * 1" * 2000 + " / 2" * 3 + ") < 1") == pytest.approx(2.5)
    assert value("max(8 / 4 / 2 - 1 - 1 * mpc.v_ref) < 0") == pytest.approx(-20.0)  # left to right, * before -
    from cosim.validate.criteria import MAX_LENGTH

    longest = "max(" + " + ".join(["mpc.u"] * ((MAX_LENGTH - 20) // 8)) + ") < 1"  # about 12,000 terms
    assert len(longest) <= MAX_LENGTH and value(longest) > 0
    too_long = longest[:-5] + " + mpc.u" * 4 + ") < 1"
    with pytest.raises(CriterionError, match=r"is 100,0\d\d characters long, more than the 100,000 a criterion"):
        parse_criterion(too_long)


def test_a_suite_with_a_deep_criterion_is_one_config_error_naming_file_and_key(built_fmus, tmp_path):
    from cosim_process import run

    (tmp_path / "base.yaml").write_text(f"time: {{stop: 1, step: 0.1}}\nparticipants:\n"
                                        f"  plant: {{fmu: '{built_fmus['VehicleLongitudinal']}'}}\n")
    deep = "max(" + "(" * 500 + "plant.v" + ")" * 500 + ") < 1"
    chain = "max(" + " + ".join(["plant.v"] * 3000) + ") < 1e9"
    (tmp_path / "suite.yaml").write_text(f"name: deep\nbase: base.yaml\ncriteria:\n  - \"{chain}\"\n"
                                         f"  - {{name: deep, expr: \"{deep}\"}}\n  - \"max({'-' * 2000}plant.v) < 1\"\n")
    for command in ("check", "validate"):
        extra = ["--out", str(tmp_path / "out")] if command == "validate" else []
        result = run(command, str(tmp_path / "suite.yaml"), *extra)
        assert result.returncode == 1 and "Traceback" not in result.stderr, result.stderr
        lines = result.stderr.strip().splitlines()
        assert lines[0] == f"cosim {command}: error: 2 problems found:", lines
        assert lines[1].startswith(f"  {tmp_path / 'suite.yaml'}:5 criteria[1].expr: 'max(((((")
        assert "nests deeper than 50 levels" in lines[1] and "nests deeper than 50 levels" in lines[2]
        assert lines[2].startswith(f"  {tmp_path / 'suite.yaml'}:6 criteria[2].expr: ")
