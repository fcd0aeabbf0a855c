"""Nothing hangs: timeouts per run and per call, and signals, also while an FMU is stuck in C.

The Faulty test FMU (tests/fmus/sources/Faulty) waits in pause() from ``hang_at`` on: a doStep
that never returns, which Python cannot interrupt. A run that must end the process is run with
``python -m cosim.cli`` as a child (tests/support/cosim_process.py).
"""

from __future__ import annotations

import math
import signal
import textwrap
import time

import pandas as pd
import pytest
from cosim_process import run, run_json, running, start, wait_for

import controllers
from controllers.base import Signal
from cosim.errors import RunTimeout
from cosim.master.calls import call_in_progress, label_calls
from cosim.runtime.guard import RunGuard


def hang_run(tmp_path, fmu, extra: str = "", hang_at: float = 0.5, stop: float = 2.0):
    path = tmp_path / "hang.yaml"
    path.write_text(textwrap.dedent(f"""\
        time: {{start: 0, stop: {stop}, step: 0.01}}
        {extra}
        participants:
          f: {{fmu: "{fmu}", parameters: {{hang_at: {hang_at}, u: 1}}}}
        """))
    return path


@pytest.mark.parametrize("limit, option", [("run", ["--timeout", "1.5"]), ("call", ["--call-timeout", "0.5"])])
def test_a_doStep_that_never_returns_ends_in_a_timeout_that_names_the_call_and_keeps_the_rows(
        test_fmus, tmp_path, limit, option):
    out = tmp_path / "out"
    started = time.monotonic()
    done = run("run", str(hang_run(tmp_path, test_fmus["Faulty"])), "--out", str(out), "-q", *option)
    assert time.monotonic() - started < 30
    assert done.returncode == 1, done.stderr
    meta = run_json(out)
    assert meta["status"] == "timeout"
    error = meta["error"]
    assert (error["type"], error["participant"], error["function"]) == ("RunTimeout", "f", "fmi2DoStep")
    assert error["time"] == pytest.approx(0.49)
    assert ("the run took longer than 1.5 s" if limit == "run" else "one call took longer than 0.5 s") in error["message"]
    assert "in progress: participant 'f', fmi2DoStep at t = 0.49 s" in done.stderr
    frame = pd.read_csv(out / "results.csv")
    assert len(frame) == 50 and frame["time"].iloc[-1] == pytest.approx(0.49)  # t = 0 .. 0.49: every completed step
    assert meta["steps_completed"] == 49 and meta["rows_recorded"] == 50


def test_the_run_file_and_the_suite_take_a_timeout(test_fmus, tmp_path):
    out = tmp_path / "out"
    done = run("run", str(hang_run(tmp_path, test_fmus["Faulty"], "timeout: {call: 0.5}")), "--out", str(out), "-q")
    assert done.returncode == 1 and run_json(out)["status"] == "timeout"
    done = run("check", str(hang_run(tmp_path, test_fmus["Faulty"], "timeout: {call: -1}")))
    assert done.returncode == 1 and "timeout.call: must be > 0, got -1" in done.stderr


@pytest.mark.parametrize("signum, code", [(signal.SIGTERM, 143), (signal.SIGINT, 130), (signal.SIGHUP, 129)])
def test_a_signal_ends_a_run_stuck_in_C_and_says_where_it_was(test_fmus, tmp_path, signum, code):
    out = tmp_path / "out"
    process = start("run", str(hang_run(tmp_path, test_fmus["Faulty"])), "--out", str(out), "-q")
    wait_for(lambda: running(out) and (out / "results.csv").exists(), what="the run to start")
    time.sleep(1.0)  # well inside the hanging doStep
    process.send_signal(signum)
    stdout, stderr = process.communicate(timeout=30)
    assert process.returncode == code, stderr
    meta = run_json(out)
    assert meta["status"] == "interrupted"
    name = signal.Signals(signum).name
    assert meta["error"]["message"] == f"interrupted by {name} during participant 'f', fmi2DoStep at t = 0.49 s"
    assert len(pd.read_csv(out / "results.csv")) == 50
    assert not list(tmp_path.glob("cosim-f-*"))


def test_sigterm_between_calls_is_handled_as_ctrl_c_and_cleans_up(built_fmus, tmp_path):
    """Not stuck: the Python handler raises at once; the partial chunk is written, FMUs freed."""
    out = tmp_path / "out"
    path = tmp_path / "long.yaml"
    path.write_text(f"time: {{start: 0, stop: 1.0e5, step: 0.01}}\nparticipants:\n"
                    f"  plant: {{fmu: '{built_fmus['VehicleLongitudinal']}', parameters: {{u: 0.1}}}}\n")
    process = start("run", str(path), "--out", str(out), "-q", "--parquet")
    wait_for(lambda: running(out) and (out / "results.csv").stat().st_size > 100_000, what="rows on disk")
    process.send_signal(signal.SIGTERM)
    _, stderr = process.communicate(timeout=30)
    assert process.returncode == 143 and "interrupted by SIGTERM" in stderr
    meta = run_json(out)
    assert meta["status"] == "interrupted" and meta["error"]["type"] == "RunInterrupted"
    csv, parquet = pd.read_csv(out / "results.csv"), pd.read_parquet(out / "results.parquet")
    assert len(csv) == len(parquet) == meta["rows_recorded"] == meta["steps_completed"] + 1  # the partial chunk too
    assert not (out / "results.parquet.parts").exists()


# -- the guard itself, on Python code (no process is ended) ------------------------------------


class _Spinner:
    def do_step(self, seconds):
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            pass


def test_the_guard_raises_a_timeout_in_python_code_with_the_labelled_call():
    spinner = _Spinner()
    label_calls(spinner, "busy", {"do_step": "compute"})
    guard = RunGuard(None, 0.2, lambda: (7, 0.7), hard_stop=None)
    with pytest.raises(RunTimeout):
        with guard:
            spinner.do_step(30.0)
    assert isinstance(guard.fired, RunTimeout)
    assert (guard.fired.participant, guard.fired.function, guard.fired.time) == ("busy", "compute", 0.7)


def test_a_labelled_call_is_found_on_the_stack_and_named_in_its_code():
    seen = {}

    class Holder:
        def run(self):
            import sys

            seen["call"] = call_in_progress(sys._getframe())

    holder = Holder()
    label_calls(holder, "ctrl", {"run": "step"})
    holder.run()
    assert seen["call"] == ("ctrl", "step")
    assert holder.run.__func__.__code__.co_name == "step of participant 'ctrl'"  # what faulthandler prints
    assert Holder.run.__code__.co_name == "run"  # the class is unchanged


def test_a_guard_that_ends_before_its_limit_never_fires_later():
    guard = RunGuard(0.1, None, lambda: (0, 0.0), hard_stop=None)
    with guard:
        pass
    time.sleep(0.3)  # past the limit: a late asynchronous RunTimeout would be raised on the next line
    total = sum(range(1000))
    assert guard.fired is None and total == 499500


# -- a Python controller that never returns ------------------------------------------------


class _StuckConfig:
    sample_period: float = 0.1


class StuckController:
    """Steps normally until t = 0.5 s, then loops for ever (a controller bug)."""

    inputs = (Signal("v", "m/s"),)
    outputs = (Signal("u", "m/s2"),)

    def __init__(self, config):
        self.sample_period = 0.1

    def reset(self):
        pass

    def step(self, t, inputs):
        while t >= 0.5 - 1e-9:
            math.sqrt(2.0)
        return {"u": 0.1}


def test_a_controller_stuck_in_python_times_out_without_ending_the_process(built_fmus, tmp_path):
    from dataclasses import dataclass

    from cosim.runner import run_system
    from cosim.scenario import parse_run_text
    from cosim.system import build_system

    if "test_stuck" not in controllers.names():
        controllers.register("test_stuck", dataclass(_StuckConfig), "loops for ever (tests)")(StuckController)
    text = textwrap.dedent(f"""\
        time: {{stop: 10.0, step: 0.1}}
        timeout: {{call: 0.5}}
        participants:
          plant: {{fmu: "{built_fmus['VehicleLongitudinal']}"}}
          ctrl: {{controller: test_stuck}}
        connections:
          - {{from: plant.v, to: ctrl.v}}
          - {{from: ctrl.u, to: plant.u}}
        """)
    result = run_system(build_system(parse_run_text(text, tmp_path / "stuck.yaml")), tmp_path / "out")
    assert isinstance(result.error, RunTimeout)
    assert (result.error.participant, result.error.function) == ("ctrl", "test_stuck.step")
    assert result.metadata["status"] == "timeout" and result.metadata["steps_completed"] == 5
    assert len(result.frame) == 6
