"""The compiled stepping loop (fmus/loop/cosim_loop.c) against the Python loop it replaces.

Every example scenario, under Gauss-Seidel and Jacobi, and the zoo's typed FMUs (FMI 2.0 and
3.0, every numeric type, multi-rate, scaled connections, a Python source between FMU steps)
are run twice in one process, with ``COSIM_LOOP=python`` and ``COSIM_LOOP=compiled``: the result
files must be identical, column by column and bit by bit (wall-time columns, the MPC's
``solve_time``, excepted: they measure the machine). Failures (an FMI error, NaN, a buffer overrun,
a request to terminate) must stop the compiled loop exactly where the Python loop stops, with the
same error and the same rows on disk.
"""

from __future__ import annotations

import json
import textwrap

import numpy as np
import pandas as pd
import pytest
from project import SCENARIOS

from cosim.master import compiled
from cosim.runner import run_system
from cosim.system import load_run_system

RUN_FILES = sorted(p for p in SCENARIOS.glob("*.yaml")
                   if not p.name.startswith(("validate_", )) and not p.name.endswith("_compare.yaml")
                   and "compare_" not in p.name)
WALL_TIME = ("solve_time",)


@pytest.fixture(autouse=True)
def _library_built(built_fmus):
    library, why = compiled.load_library()
    assert library is not None, why  # cosim build-fmus builds it with the FMUs


def _run(path, tmp_path, monkeypatch, mode, algorithm=None, formats=("csv",)):
    monkeypatch.setenv(compiled.ENV, mode)
    system = load_run_system(path, algorithm=algorithm)
    out = tmp_path / f"{mode}-{algorithm}"
    result = run_system(system, out, formats=formats)
    meta = json.loads((out / "run.json").read_text())
    return result, meta, out


def _same_results(a, b) -> list[str]:
    frame_a, frame_b = pd.read_csv(a / "results.csv"), pd.read_csv(b / "results.csv")
    assert list(frame_a.columns) == list(frame_b.columns)
    assert len(frame_a) == len(frame_b)
    differ = []
    for column in frame_a.columns:
        if column.endswith(WALL_TIME):
            continue
        x, y = frame_a[column].to_numpy(), frame_b[column].to_numpy()
        if x.dtype.kind == "f":
            same = np.array_equal(x.view(np.int64), y.view(np.int64))  # bit by bit (NaN included)
        else:
            same = np.array_equal(x, y)
        if not same:
            differ.append(column)
    return differ


def test_every_example_run_file_is_compared():
    """The YAML files left out are suites and comparisons (no participants of their own)."""
    import yaml

    for path in SCENARIOS.glob("*.yaml"):
        if path not in RUN_FILES:
            assert "participants" not in yaml.safe_load(path.read_text()), path.name
    assert len(RUN_FILES) == 8


def _as_fmi3(path, folder):
    """The run file with every FMU swapped for its FMI 3.0 build (paths made absolute)."""
    text = path.read_text().replace("../fmus/build/", f"{SCENARIOS.parent}/fmus/build/").replace(".fmu", "-fmi3.fmu")
    text = text.replace("file: paper1_road.csv", f"file: {SCENARIOS / 'paper1_road.csv'}")
    copy = folder / path.name
    copy.write_text(text)
    return copy


@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
@pytest.mark.parametrize("path", RUN_FILES, ids=[p.stem for p in RUN_FILES])
def test_example_scenario_bit_identical(path, algorithm, fmi, tmp_path, monkeypatch):
    if fmi == 3:
        path = _as_fmi3(path, tmp_path)
        assert "-fmi3.fmu" in path.read_text()
    python, meta_py, out_py = _run(path, tmp_path, monkeypatch, "python", algorithm)
    fast, meta_c, out_c = _run(path, tmp_path, monkeypatch, "compiled", algorithm)
    assert python.ok and fast.ok, (python.error, fast.error)
    assert meta_py["loop"]["engine"] == "python" and meta_c["loop"] == {"engine": "compiled"}
    assert {f["fmi_version"] for f in meta_c["fmus"].values()} == {fmi}
    assert meta_c["rows_recorded"] == meta_py["rows_recorded"] == meta_py["steps_total"] + 1
    assert _same_results(out_py, out_c) == []


ZOO_RUN = """\
    time: {{stop: 2.0, step: 0.01}}
    algorithm: {algorithm}
    participants:
      osc: {{fmu: "{vdp}", parameters: {{mu: 1.5}}}}
      echo: {{fmu: "{types}", step: {echo_step}}}
      src: {{source: {{r: {{profile: piecewise_linear, times: [0, 1, 2], values: [0, 0.6, -0.2], unit: "1"}}}}, step: 0.05}}
    connections:
      - {{from: osc.x0, to: echo.real_in, scale: 2.5, offset: -0.125}}
      - {{from: src.r, to: osc.u, scale: 1.5, offset: 0.25}}
    record: [osc.x0, osc.x1, echo.real_out, {typed}]
    """
TYPED_FMI2 = "echo.steps, echo.flag, echo.mode, echo.int_out, echo.bool_out"
TYPED_FMI3 = TYPED_FMI2 + ", echo.count, echo.ucount, echo.f32_out, echo.i8_out, echo.u64_out, echo.i64_out"


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("echo_step", [0.01, 0.02])
def test_typed_multirate_zoo_bit_identical(zoo_fmus, tmp_path, monkeypatch, fmi, algorithm, echo_step):
    suffix = "" if fmi == 2 else "-fmi3"
    typed = TYPED_FMI2 if fmi == 2 else TYPED_FMI3
    path = tmp_path / "zoo.yaml"
    path.write_text(textwrap.dedent(ZOO_RUN.format(
        algorithm=algorithm, vdp=zoo_fmus["ZooVanDerPol" + suffix], types=zoo_fmus["ZooTypes" + suffix],
        echo_step=echo_step, typed=typed)))
    python, _, out_py = _run(path, tmp_path, monkeypatch, "python", formats=("csv", "parquet"))
    monkeypatch.setenv(compiled.ENV, "auto")
    system = load_run_system(path)
    out_c = tmp_path / "auto"
    fast = run_system(system, out_c, formats=("csv", "parquet"))
    meta = json.loads((out_c / "run.json").read_text())
    assert python.ok and fast.ok, (python.error, fast.error)
    if echo_step == 0.01:
        assert meta["loop"] == {"engine": "compiled"}
    else:
        assert meta["loop"]["engine"] == "python" and "n > 1" in meta["loop"]["reason"]
    assert _same_results(out_py, out_c) == []
    a, b = pd.read_parquet(out_py / "results.parquet"), pd.read_parquet(out_c / "results.parquet")
    pd.testing.assert_frame_equal(a, b, check_exact=True)
    assert (python.frame.dtypes == fast.frame.dtypes).all()
    if fmi == 3 and echo_step == 0.01:
        assert b["echo.ucount"].dtype == np.uint64 and b["echo.flag"].dtype == bool
        assert b["echo.count"].iloc[-1] > 2 ** 53  # an Int64 past 2^53, exact


def test_multirate_fmus_with_real_outputs_run_compiled(built_fmus, tmp_path, monkeypatch):
    """The actuator at 0.01 s, the plant at 0.02 s (published at t_k+2), a source every 0.05 s."""
    path = tmp_path / "chain.yaml"
    path.write_text(textwrap.dedent(f"""\
        time: {{stop: 3.0, step: 0.01}}
        participants:
          cmd: {{source: {{delta_cmd: {{profile: step, times: [0, 0.5], values: [0, 0.05], unit: rad}}}}, step: 0.05}}
          actuator: {{fmu: "{built_fmus['StepperActuator']}", parameters: {{gear_ratio: 5.0, microsteps: 4}}}}
          plant: {{fmu: "{built_fmus['BicycleLateral-fmi3']}", parameters: {{vx: 15.0}}, step: 0.02}}
        connections:
          - {{from: cmd.delta_cmd, to: actuator.delta_cmd}}
          - {{from: actuator.delta, to: plant.delta}}
        record: [actuator.delta, plant.y, plant.psi]
        """))
    _, _, out_py = _run(path, tmp_path, monkeypatch, "python")
    _, meta, out_c = _run(path, tmp_path, monkeypatch, "compiled")
    assert meta["loop"] == {"engine": "compiled"}
    assert _same_results(out_py, out_c) == []
    frame = pd.read_csv(out_c / "results.csv")
    assert frame["plant.y"].abs().max() > 0  # the step reached the plant


def _faulty(tmp_path, fmu, params, on_nan="fail", stop=10.0):
    path = tmp_path / "faulty.yaml"
    path.write_text(textwrap.dedent(f"""\
        time: {{stop: {stop}, step: 0.1}}
        on_nan: {on_nan}
        participants:
          src: {{source: {{u: {{profile: constant, value: 1.0, unit: "1"}}}}, step: 0.5}}
          faulty: {{fmu: "{fmu}", parameters: {params}}}
        connections:
          - {{from: src.u, to: faulty.u, scale: 2.0}}
        record: [faulty.y]
        """))
    return path


@pytest.mark.parametrize("suffix", ["", "-fmi3"])
@pytest.mark.parametrize("params,error", [("{fail_at: 7.0}", "FMICallError"), ("{nan_at: 5.0}", "NonFiniteOutputError")])
def test_failures_stop_where_the_python_loop_stops(test_fmus, tmp_path, monkeypatch, suffix, params, error):
    path = _faulty(tmp_path, test_fmus["Faulty" + suffix], params)
    python, meta_py, out_py = _run(path, tmp_path, monkeypatch, "python")
    fast, meta_c, out_c = _run(path, tmp_path, monkeypatch, "compiled")
    assert type(python.error).__name__ == type(fast.error).__name__ == error
    assert str(python.error) == str(fast.error)
    assert meta_c["error"] == meta_py["error"]
    assert meta_c["steps_completed"] == meta_py["steps_completed"] < meta_py["steps_total"]
    assert _same_results(out_py, out_c) == []


def test_nan_warning_goes_on_in_the_compiled_loop(test_fmus, tmp_path, monkeypatch, caplog):
    path = _faulty(tmp_path, test_fmus["Faulty"], "{nan_at: 5.0}", on_nan="warn")
    _, _, out_py = _run(path, tmp_path, monkeypatch, "python")
    caplog.clear()
    fast, meta, out_c = _run(path, tmp_path, monkeypatch, "compiled")
    assert fast.ok and meta["loop"] == {"engine": "compiled"}
    assert any("'y' is nan" in r.getMessage() for r in caplog.records)
    assert _same_results(out_py, out_c) == []
    assert pd.read_csv(out_c / "results.csv")["faulty.y"].isna().sum() == 51  # t = 5.0 .. 10.0


def test_buffer_overrun_is_caught_in_the_compiled_loop(test_fmus, tmp_path, monkeypatch):
    path = tmp_path / "overrun.yaml"
    path.write_text(textwrap.dedent(f"""\
        time: {{stop: 1.0, step: 0.1}}
        participants:
          faulty: {{fmu: "{test_fmus['Faulty-fmi3']}", parameters: {{overrun: 3}}}}
        record: ["faulty.arr[1]", faulty.y]
        """))
    python, _, _ = _run(path, tmp_path, monkeypatch, "python")
    fast, _, _ = _run(path, tmp_path, monkeypatch, "compiled")
    assert type(fast.error).__name__ == "ValueRangeError"
    assert str(fast.error) == str(python.error)


@pytest.mark.parametrize("suffix", ["", "-fmi3"])
def test_termination_request_ends_the_compiled_loop_like_the_python_loop(zoo_fmus, tmp_path, monkeypatch, suffix):
    fmu = zoo_fmus["ZooTerminate" + suffix]
    path = tmp_path / "terminate.yaml"
    path.write_text(textwrap.dedent(f"""\
        time: {{stop: 10.0, step: 0.1}}
        participants:
          stopper: {{fmu: "{fmu}"}}
        """))
    python, meta_py, out_py = _run(path, tmp_path, monkeypatch, "python")
    fast, meta_c, out_c = _run(path, tmp_path, monkeypatch, "compiled")
    assert meta_c["loop"] == {"engine": "compiled"}
    assert meta_c["status"] == meta_py["status"] == "terminated"
    assert meta_c["termination"] == meta_py["termination"]
    assert meta_c["steps_completed"] == meta_py["steps_completed"] < 100
    assert _same_results(out_py, out_c) == []


def test_runs_that_the_loop_cannot_take_say_why(zoo_fmus, tmp_path, monkeypatch):
    path = tmp_path / "strings.yaml"
    path.write_text(textwrap.dedent(f"""\
        time: {{stop: 0.5, step: 0.1}}
        participants:
          t: {{fmu: "{zoo_fmus['ZooTypes']}"}}
        record: [t.label, t.steps]
        """))
    result, meta, _ = _run(path, tmp_path, monkeypatch, "auto")
    assert result.ok and meta["loop"] == {"engine": "python",
                                          "reason": "no participant is an FMU the loop can step"}
    strict, meta, _ = _run(path, tmp_path, monkeypatch, "compiled")
    assert isinstance(strict.error, compiled.CompiledLoopUnavailable)
    assert "COSIM_LOOP=compiled, but the compiled loop cannot run this system: no participant" in str(strict.error)
    assert meta["status"] == "failed"


def test_a_missing_library_falls_back_to_the_python_loop(built_fmus, tmp_path, monkeypatch):
    monkeypatch.setattr(compiled, "_library", None)
    monkeypatch.setenv(compiled.LIBRARY_ENV, str(tmp_path / "absent.so"))
    result, meta, _ = _run(SCENARIOS / "demo_pi_speed.yaml", tmp_path, monkeypatch, "auto")
    monkeypatch.setattr(compiled, "_library", None)  # forget the absent library again
    assert result.ok
    assert meta["loop"]["engine"] == "python" and "is not built (cosim build-fmus builds it)" in meta["loop"]["reason"]


def test_sources_of_real_profiles_are_evaluated_in_c(built_fmus, tmp_path, monkeypatch):
    """The demo's road (step, constant and piecewise-linear profiles) is evaluated by the loop:
    Python evaluates it only at setup, and the results are those of the Python loop."""
    from cosim.participants.sources import SourceParticipant

    calls = []
    original = SourceParticipant._evaluate
    monkeypatch.setattr(SourceParticipant, "_evaluate", lambda self, t: (calls.append(t), original(self, t)))
    path = SCENARIOS / "demo_pi_speed.yaml"
    _, _, out_py = _run(path, tmp_path, monkeypatch, "python")
    python_calls, calls[:] = len(calls), []
    _, meta, out_c = _run(path, tmp_path, monkeypatch, "compiled")
    assert python_calls == meta["steps_total"] + 1 and calls == [0.0]
    assert _same_results(out_py, out_c) == []
