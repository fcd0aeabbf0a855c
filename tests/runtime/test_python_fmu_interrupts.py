"""Timeouts and signals while Python code runs inside an FMU call (a PythonFMU's doStep).

An exception raised in the run's thread while it executes the FMU's embedded Python is caught by
the FMU's C wrapper (fmi2Fatal) and may crash the process. The run guard raises nothing there: it
stops the run before its next step, or, if the call never returns, ends the process from outside
as for C code; the status is ``timeout`` or ``interrupted`` whatever the FMU does.
"""

from __future__ import annotations

import os
import signal
import textwrap
import time
from pathlib import Path

import pytest
from cosim_process import run, run_json, running, start, wait_for
from project import TEST_FMU_SOURCES, require_module


@pytest.fixture(scope="module")
def busy_car(tmp_path_factory):
    require_module("pythonfmu", "builds the PythonFMU of these tests")
    from pythonfmu.builder import FmuBuilder

    return FmuBuilder.build_FMU(TEST_FMU_SOURCES / "BusyCar.py", dest=tmp_path_factory.mktemp("busy-car"))


def busy_run(tmp_path, fmu, extra: str = "", hang_at: float = 1e300, init_busy: float = 0.0, busy: float = 0.05) -> str:
    path = tmp_path / "busy.yaml"
    path.write_text(textwrap.dedent(f"""\
        kind: run
        name: busy
        time: {{start: 0, stop: 100, step: 0.1}}
        participants:
          car: {{fmu: "{fmu}", parameters: {{busy: {busy}, hang_at: {hang_at}, init_busy: {init_busy}}}}}
          road: {{source: {{u: {{profile: constant, value: 0.1}}}}}}
        connections:
          - {{from: road.u, to: car.u}}
        record: [car.v]
        """) + extra)
    return str(path)


@pytest.mark.parametrize("loop", ["auto", "python"])
@pytest.mark.parametrize("option, busy", [
    (("--timeout", "5"), 0.05),         # 5 s: past loading, somewhere in the steps
    (("--call-timeout", "1.5"), 3.0),   # in the first doStep (3 s of Python), never in the instantiation
])
def test_a_timeout_inside_a_python_fmu_is_a_timeout(busy_car, tmp_path, loop, option, busy):
    out = tmp_path / "out"
    done = run("run", busy_run(tmp_path, busy_car, busy=busy), "--out", str(out), "-q", *option,
               env={**os.environ, "COSIM_LOOP": loop})
    assert done.returncode == 1, done.stderr  # never a segfault
    assert "fmi2Fatal" not in done.stderr
    meta = run_json(out)
    assert meta["status"] == "timeout" and meta["error"]["type"] == "RunTimeout"
    assert meta["error"]["participant"] == "car"
    assert meta["rows_recorded"] == meta["steps_completed"] + 1 > 1  # stopped at a step's boundary
    if busy > 1:  # the first doStep timed out, and ended the run after it
        assert meta["steps_completed"] == 1 and meta["error"]["function"] == "fmi2DoStep"


@pytest.mark.parametrize("signum, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143), (signal.SIGHUP, 129)])
def test_a_signal_inside_a_python_fmu_interrupts_the_run(busy_car, tmp_path, signum, code):
    out = tmp_path / "out"
    process = start("run", busy_run(tmp_path, busy_car), "--out", str(out), "-q")
    wait_for(lambda: running(out), what="the run to start")
    time.sleep(1.0)  # well inside the steps, nearly always inside the FMU's Python
    process.send_signal(signum)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == code, stderr
    assert f"cosim run: interrupted by {signal.Signals(signum).name}" in stderr
    meta = run_json(out)
    assert meta["status"] == "interrupted" and meta["error"]["type"] == "RunInterrupted"


def test_a_python_fmu_that_never_returns_ends_the_process_from_outside(busy_car, tmp_path):
    """Nothing can be raised inside the FMU's endless Python loop: the guard's hard stop ends the
    process after its grace, with the rows and the timeout record written."""
    out = tmp_path / "out"
    done = run("run", busy_run(tmp_path, busy_car, hang_at=1.0), "--out", str(out), "-q", "--call-timeout", "1")
    assert done.returncode == 1
    assert "the call did not return, so the process ends here" in done.stderr
    meta = run_json(out)
    assert meta["status"] == "timeout" and meta["steps_completed"] == 9 and meta["rows_recorded"] == 10


def test_a_signal_while_check_initialises_a_python_fmu_is_not_lost(busy_car, tmp_path):
    """Ctrl-C while a PythonFMU runs Python in its initialisation: no stepping loop takes the stop
    up; the guard raises it when the initialisation ends. ``cosim check`` never says ok then."""
    process = start("check", busy_run(tmp_path, busy_car, init_busy=3.0))
    time.sleep(2.0)
    process.send_signal(signal.SIGINT)
    stdout, stderr = process.communicate(timeout=60)
    assert process.returncode == 130, stderr
    # raised when the initialisation returns, or (on a slow machine, past the guard's grace) the
    # process ended from outside: either way interrupted, never "ok"
    assert "interrupted by SIGINT" in stderr and "ok (" not in stdout


def test_after_a_python_fmu_has_run_the_guard_still_interrupts_python_code(busy_car, tmp_path):
    """Once the PythonFMU is freed, nothing of it runs: a labelled Python call in the same process
    is interrupted at once again (the guard does not wait for a call that never returns)."""
    from cosim.errors import RunTimeout
    from cosim.master.calls import embedded_python, label_calls
    from cosim.runner import run_system
    from cosim.runtime.guard import RunGuard
    from cosim.system import load_system

    run_file = busy_run(tmp_path, busy_car)
    Path(run_file).write_text(Path(run_file).read_text().replace("stop: 100", "stop: 0.3"))
    result = run_system(load_system(run_file), None)
    assert result.ok, result.error
    assert not embedded_python()

    class Spinner:
        def spin(self):
            while True:
                pass

    spinner = Spinner()
    label_calls(spinner, "busy", {"spin": "compute"})
    with pytest.raises(RunTimeout):
        with RunGuard(None, 0.2, lambda: (0, 0.0), hard_stop=None):
            spinner.spin()
