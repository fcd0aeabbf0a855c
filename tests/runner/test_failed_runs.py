"""A run that fails part way keeps every step before the failure on disk, plus an error record."""

import json
import math
import textwrap
from dataclasses import dataclass

import numpy as np
import pandas as pd
import pytest

import controllers
from controllers.base import Signal
from cosim.cli import main


@dataclass(frozen=True)
class FailingConfig:
    sample_period: float = 0.1
    fail_at: float = 1e300     # [s] raise from this time on
    nan_at: float = 1e300      # [s] output NaN from this time on


class FailingController:
    """u = 0.5 until ``fail_at`` (then raises) or ``nan_at`` (then outputs NaN)."""

    inputs = (Signal("v", "m/s"),)
    outputs = (Signal("u", "m/s2"),)

    def __init__(self, config):
        self.config = config
        self.sample_period = config.sample_period

    def reset(self):
        pass

    def step(self, t, inputs):
        if t >= self.config.fail_at - 1e-9:
            raise RuntimeError("sensor fusion diverged")
        return {"u": math.nan if t >= self.config.nan_at - 1e-9 else 0.5}


if "test_failing" not in controllers.names():
    controllers.register("test_failing", FailingConfig, "fails on purpose (tests)")(FailingController)


def write_run(tmp_path, fmu, params, on_nan="fail"):
    path = tmp_path / "run.yaml"
    path.write_text(textwrap.dedent(f"""\
        time: {{stop: 100.0, step: 0.1}}
        on_nan: {on_nan}
        participants:
          plant: {{fmu: "{fmu}", parameters: {{v0: 5.0}}}}
          ctrl: {{controller: test_failing, parameters: {params}}}
        connections:
          - {{from: plant.v, to: ctrl.v}}
          - {{from: ctrl.u, to: plant.u}}
        record: [plant.v, ctrl.u]
        """))
    return path


@pytest.mark.parametrize("fmt", ["csv", "parquet"])
def test_failure_at_step_700_of_1000_leaves_700_steps_and_the_error(built_fmus, tmp_path, fmt, capsys):
    path = write_run(tmp_path, built_fmus["VehicleLongitudinal"], "{fail_at: 70.0}")
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out), "--format", fmt, "-q"]) == 1
    err = capsys.readouterr().err
    assert "participant 'ctrl' (test_failing) failed at t = 70 s: RuntimeError: sensor fusion diverged" in err
    assert "700 of 1000 steps done" in err
    frame = pd.read_csv(out / "results.csv") if fmt == "csv" else pd.read_parquet(out / "results.parquet")
    assert len(frame) == 701  # t = 0 and the 700 completed steps
    assert frame["time"].iloc[-1] == pytest.approx(70.0)
    assert frame["plant.v"].iloc[-1] > 5.0
    # the row of t = 70 s holds the plant at 70 s and no command: the controller failed computing it
    assert np.isnan(frame["ctrl.u"].iloc[-1]) and (frame["ctrl.u"].iloc[:-1] == 0.5).all()
    meta = json.loads((out / "run.json").read_text())
    assert meta["status"] == "failed" and meta["steps_completed"] == 700 and meta["rows_recorded"] == 701
    assert meta["error"]["type"] == "ControllerError" and "sensor fusion" in meta["error"]["message"]


def test_nan_fails_the_run_or_warns(built_fmus, tmp_path):
    path = write_run(tmp_path, built_fmus["VehicleLongitudinal"], "{nan_at: 2.0}")
    assert main(["run", str(path), "--out", str(tmp_path / "fail"), "-q"]) == 1
    meta = json.loads((tmp_path / "fail" / "run.json").read_text())
    assert meta["error"]["type"] == "NonFiniteOutputError"
    assert meta["error"]["participant"] == "ctrl" and meta["error"]["variable"] == "u"
    assert meta["error"]["time"] == pytest.approx(2.1)  # the output computed in the step from 2.0
    assert len(pd.read_csv(tmp_path / "fail" / "results.csv")) == 21

    path = write_run(tmp_path, built_fmus["VehicleLongitudinal"], "{nan_at: 2.0}", on_nan="warn")
    assert main(["run", str(path), "--out", str(tmp_path / "warn"), "-q"]) == 0
    frame = pd.read_csv(tmp_path / "warn" / "results.csv")
    assert len(frame) == 1001 and frame["ctrl.u"].isna().sum() == 981  # the command computed at 2.0 on


def write_faulty_run(tmp_path, fmu, params, on_nan="fail", stop=100.0):
    path = tmp_path / f"faulty-{abs(hash((str(fmu), params)))}.yaml"
    path.write_text(textwrap.dedent(f"""\
        time: {{stop: {stop}, step: 0.1}}
        on_nan: {on_nan}
        participants:
          src: {{source: {{u: {{profile: constant, value: 1.0, unit: "1"}}}}}}
          faulty: {{fmu: "{fmu}", parameters: {params}}}
        connections:
          - {{from: src.u, to: faulty.u}}
        record: [faulty.y]
        """))
    return path


@pytest.mark.parametrize("suffix,function,status", [("", "fmi2DoStep", "fmi2Error"),
                                                     ("-fmi3", "fmi3DoStep", "fmi3Error")])
def test_fmu_returning_error_from_dostep(test_fmus, tmp_path, suffix, function, status, capsys):
    path = write_faulty_run(tmp_path, test_fmus["Faulty" + suffix], "{fail_at: 70.0}")
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out), "-q"]) == 1
    err = capsys.readouterr().err
    assert f"participant 'faulty': {function} returned {status} at t = 69.9 s" in err
    assert "failing on purpose (fail_at = 70 s)" in err  # the FMU's own log message
    meta = json.loads((out / "run.json").read_text())
    assert meta["error"] == {**meta["error"], "type": "FMICallError", "participant": "faulty",
                             "function": function, "status": status}
    frame = pd.read_csv(out / "results.csv")
    assert len(frame) == 700 and frame["faulty.y"].iloc[-1] == pytest.approx(69.9)


def test_fmu_nan_output_fails_or_warns(test_fmus, tmp_path):
    path = write_faulty_run(tmp_path, test_fmus["Faulty"], "{nan_at: 5.0}", stop=10.0)
    assert main(["run", str(path), "--out", str(tmp_path / "fail"), "-q"]) == 1
    meta = json.loads((tmp_path / "fail" / "run.json").read_text())
    assert meta["error"]["type"] == "NonFiniteOutputError"
    assert (meta["error"]["participant"], meta["error"]["variable"]) == ("faulty", "y")
    assert meta["error"]["time"] == pytest.approx(5.0)
    path = write_faulty_run(tmp_path, test_fmus["Faulty"], "{nan_at: 5.0}", on_nan="warn", stop=10.0)
    assert main(["run", str(path), "--out", str(tmp_path / "warn"), "-q"]) == 0
    assert pd.read_csv(tmp_path / "warn" / "results.csv")["faulty.y"].isna().sum() == 51


def test_fmu_that_aborts_the_process_still_leaves_metadata_and_full_chunks(test_fmus, tmp_path):
    import signal
    import subprocess
    import sys

    path = write_faulty_run(tmp_path, test_fmus["Faulty"], "{abort_at: 70.0}")
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "cosim.cli", "run", str(path), "--out", str(out), "-q"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == -signal.SIGABRT
    meta = json.loads((out / "run.json").read_text())
    assert meta["status"] == "running"  # written before the first step; the process died
    frame = pd.read_csv(out / "results.csv")
    assert len(frame) == 500  # every full chunk of 500 rows reached the disk


@dataclass(frozen=True)
class BrokenConfig:
    sample_period: float = 0.1
    returns: str = "none"  # none | missing | text


class BrokenController:
    """Returns something that is not a mapping of numbers (a programming error in a controller)."""

    inputs = (Signal("v", "m/s"),)
    outputs = (Signal("u", "m/s2"),)

    def __init__(self, config):
        self.config = config
        self.sample_period = config.sample_period

    def reset(self):
        pass

    def step(self, t, inputs):
        return {"none": None, "missing": {}, "text": {"u": "fast"}}[self.config.returns]


if "test_broken" not in controllers.names():
    controllers.register("test_broken", BrokenConfig, "returns rubbish on purpose (tests)")(BrokenController)


@pytest.mark.parametrize("returns,message", [("none", "returned NoneType at t = 0 s, not a mapping"),
                                             ("missing", "returned no value for output 'u'"),
                                             ("text", "returned a value that is not a number")])
def test_a_controller_returning_rubbish_fails_the_run_with_a_clear_error(built_fmus, tmp_path, returns, message):
    path = tmp_path / "broken.yaml"
    path.write_text(write_run(tmp_path, built_fmus["VehicleLongitudinal"], "{}").read_text()
                    .replace("{controller: test_failing, parameters: {}}",
                             f"{{controller: test_broken, parameters: {{returns: {returns}}}}}"))
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out), "-q"]) == 1
    meta = json.loads((out / "run.json").read_text())
    assert meta["status"] == "failed" and meta["error"]["type"] == "ControllerError"
    assert message in meta["error"]["message"]
    assert meta["error"]["participant"] == "ctrl" and meta["error"]["time"] == 0.0


def test_an_interrupted_run_says_so_in_run_json(built_fmus, tmp_path):
    """Ctrl-C during a run (here: raised from inside a controller step at t = 1 s) is recorded as
    an interrupted run with the steps done so far, and is not swallowed."""
    from cosim.runner import run_system
    from cosim.system import load_system

    system = load_system(write_run(tmp_path, built_fmus["VehicleLongitudinal"], "{}"))
    controller = system.participants["ctrl"].controller

    def interrupt(t, inputs):
        if t >= 1.0:
            raise KeyboardInterrupt
        return {"u": 0.5}

    controller.step = interrupt
    with pytest.raises(KeyboardInterrupt):
        run_system(system, tmp_path / "out")
    meta = json.loads((tmp_path / "out" / "run.json").read_text())
    assert meta["status"] == "interrupted" and meta["error"]["type"] == "KeyboardInterrupt"
    assert meta["steps_completed"] == 10
