"""Bad inputs and edge cases found in review: each gets a clear error, nothing passes silently."""

import json
import textwrap

import numpy as np
import pandas as pd
import pytest

from cosim.documents.loader import parse_yaml
from cosim.errors import ConfigError
from cosim.scenario import parse_run_text
from cosim.system import build_system
from cosim.validate.criteria import CriterionError, evaluate, parse_criterion


def problems_of(text, file="x.yaml"):
    with pytest.raises(ConfigError) as info:
        build_system(parse_run_text(textwrap.dedent(text), file))
    return [str(p) for p in info.value.problems]


def test_time_grid_problems_are_found_before_the_run(built_fmus):
    fmu = built_fmus["VehicleLongitudinal"]
    found = problems_of(f"time: {{stop: 1.05, step: 0.1}}\nparticipants:\n  p: {{fmu: \"{fmu}\", step: 0.3}}\n")
    assert any("time.stop: the run length 1.05 s is not a whole number of communication steps" in p for p in found)
    found = problems_of(f"time: {{stop: 1.0, step: 0.1}}\nparticipants:\n  p: {{fmu: \"{fmu}\", step: 0.3}}\n")
    assert any("participants.p.step: step 0.3 s does not divide the run length 1 s" in p for p in found), found
    found = problems_of(f"time: {{stop: 1.0, step: 1.0e-10}}\nparticipants:\n  p: {{fmu: \"{fmu}\"}}\n")
    assert any("time.step: 1e-10 s cannot be a time here" in p for p in found), found


def test_yaml_12_floats_without_a_dot_are_numbers():
    assert parse_yaml("a: 1e-3\nb: -2E+5\nc: abc1e3\n", "x") == {"a": 0.001, "b": -200000.0, "c": "abc1e3"}


def test_connection_conversion_declarations(built_fmus):
    base = """\
        time: {stop: 1, step: 0.1}
        participants:
          src: {source: {t: {profile: constant, value: 1.0, unit: deg}}}
          p: {fmu: "FMU"}
        connections:
          - {from: src.t, to: p.theta, CONV}
        """.replace("FMU", str(built_fmus["VehicleLongitudinal"]))
    found = problems_of(base.replace("CONV", "convert: auto, scale: 2.0"))
    assert any("connections[0].convert: convert: auto takes the conversion from the units; remove scale" in p
               for p in found), found
    # an explicit scale of 1 is a declared conversion too: no unit mismatch reported
    system = build_system(parse_run_text(textwrap.dedent(base.replace("CONV", "scale: 1.0")), "x.yaml"))
    assert system.connections[0].scale == 1.0


def test_empty_fmu_path_and_misplaced_keys():
    found = problems_of("""\
        time: {stop: 1, step: 0.1}
        participants:
          p: {fmu: ""}
          c: {controller: pi_speed, logging: true}
        metrics: {kind: [a]}
        connections:
        """)
    assert any("participants.p.fmu: expected the path of an .fmu file, got an empty string" in p for p in found)
    assert any("participants.c.logging: logging applies to FMU participants only" in p for p in found)
    assert any("metrics.kind: expected the name of a metrics kind" in p for p in found)


def test_criteria_fail_on_nan_and_reject_constant_or_repeated_forms():
    frame = pd.DataFrame({"time": np.arange(5) * 0.1, "p.x": [0.0, 0.5, np.nan, np.nan, np.nan]})
    for text in ("overshoot(p.x, target=1) < 0.1", "settling_time(p.x, target=0, band=0.6) < 1",
                 "max(p.x) < 1", "time_above(p.x, bound=2) < 1"):
        outcome = evaluate(parse_criterion(text), frame)
        assert not outcome.passed and np.isnan(outcome.value), text
    with pytest.raises(CriterionError, match="refers to no recorded signal"):
        parse_criterion("max(1) < 0")
    with pytest.raises(CriterionError, match="'target' given twice"):
        parse_criterion("settling_time(x, target=1, target=2, band=1) < 1")
    with pytest.raises(CriterionError, match="window .* is empty"):
        parse_criterion("max(x) < 1", after=5.0, before=2.0)


def test_run_json_is_strict_json_even_with_a_nan_in_the_error(test_fmus, tmp_path):
    from cosim.cli import main
    from cosim.runner import strict_json

    assert strict_json({"a": float("nan"), "b": [float("inf"), -float("inf"), 1.0]}) == \
        {"a": "nan", "b": ["inf", "-inf", 1.0]}
    path = tmp_path / "nan.yaml"
    path.write_text(textwrap.dedent(f"""\
        time: {{stop: 1.0, step: 0.1}}
        participants:
          src: {{source: {{u: {{profile: constant, value: 1.0, unit: "1"}}}}}}
          f: {{fmu: "{test_fmus['Faulty']}", parameters: {{nan_at: 0.5}}}}
        connections:
          - {{from: src.u, to: f.u}}
        """))
    assert main(["run", str(path), "--out", str(tmp_path / "out"), "-q"]) == 1
    meta = json.loads((tmp_path / "out" / "run.json").read_text(),
                      parse_constant=lambda c: pytest.fail(f"bare {c} in run.json"))
    assert meta["error"]["type"] == "NonFiniteOutputError" and meta["error"]["value"] == "nan"


def test_a_failed_runs_fmu_is_freed_not_pooled(test_fmus):
    from cosim.participants import fmu_pool
    from cosim.runner import run_system

    text = textwrap.dedent(f"""\
        time: {{stop: 1.0, step: 0.1}}
        participants:
          src: {{source: {{u: {{profile: constant, value: 1.0, unit: "1"}}}}}}
          f: {{fmu: "{test_fmus['Faulty']}", parameters: {{nan_at: NAN}}}}
        connections:
          - {{from: src.u, to: f.u}}
        """)
    fmu_pool.enable()
    try:
        assert run_system(build_system(parse_run_text(text.replace("NAN", "1.0e+300"), "x.yaml"))).ok
        assert fmu_pool.statistics()["pooled"] == 1
        failed = run_system(build_system(parse_run_text(text.replace("NAN", "0.5"), "x.yaml")))
        assert type(failed.error).__name__ == "NonFiniteOutputError"
        assert fmu_pool.statistics()["pooled"] == 0  # the instance that saw the failure was freed
    finally:
        fmu_pool.enable(False)
