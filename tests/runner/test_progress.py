"""Progress output that fits where it goes: plain lines in a log (no carriage returns), a bar on
a terminal, nothing with --quiet (a real cosim process, its stderr a pipe as in CI)."""

import os
import select
import time

from cosim_process import run
from pi_suite import CRITERIA, MATRIX, base_run, suite_file

from cosim.runtime.progress import Progress

LONG_RUN = "scenarios/paper2_obstacle.yaml"  # 2000 steps, a Python participant in each: about 0.2 s


def test_a_run_in_a_log_prints_plain_lines_and_no_carriage_return(built_fmus, tmp_path):
    env = {**os.environ, "COSIM_PROGRESS_INTERVAL": "0.02"}
    done = run("run", LONG_RUN, "--out", str(tmp_path / "a"), env=env)
    assert done.returncode == 0, done.stderr
    lines = [line for line in done.stderr.splitlines() if line.startswith("paper2_obstacle: ")]
    assert lines and all(" steps (" in line and "/2000" in line for line in lines), done.stderr
    assert "\r" not in done.stderr and "\x1b" not in done.stderr


def test_quiet_prints_nothing(built_fmus, tmp_path):
    env = {**os.environ, "COSIM_PROGRESS_INTERVAL": "0.02"}
    done = run("run", LONG_RUN, "--out", str(tmp_path / "q"), "--quiet", env=env)
    assert done.returncode == 0 and done.stderr == "" and done.stdout == ""


def test_a_suite_in_a_log_prints_one_line_per_finished_run(built_fmus, tmp_path):
    base_run(tmp_path, built_fmus["VehicleLongitudinal"])
    path = suite_file(tmp_path, MATRIX, CRITERIA)
    done = run("validate", str(path), "--out", str(tmp_path / "out"), "--workers", "0")
    assert done.returncode == 0, done.stderr
    lines = [line for line in done.stderr.splitlines() if line.startswith("t: [")]
    assert len(lines) == 4 and lines[0].startswith("t: [1/4] gain=soft,mass=1200: pass, ") and lines[3].startswith(
        "t: [4/4] ")
    assert "\r" not in done.stderr


def test_on_a_terminal_it_is_a_bar():
    master, slave = os.openpty()
    with os.fdopen(slave, "w") as stream:
        progress = Progress(100, "demo", "step", stream=stream)
        assert progress.terminal
        time.sleep(1.1)  # the bar appears after a second
        for done in range(0, 101, 10):
            progress.update(done)
        progress.close()
        stream.flush()
    shown = b""
    while select.select([master], [], [], 0.2)[0]:
        try:
            chunk = os.read(master, 65536)
        except OSError:
            break
        if not chunk:
            break
        shown += chunk
    os.close(master)
    assert b"\r" in shown and b"demo:" in shown and b"/100 [" in shown  # tqdm redraws in place


def test_a_long_preparation_reminds_the_log_that_it_is_still_working(monkeypatch):
    """Issue 25 item 13: one compile can take minutes; while nothing new is said for
    COSIM_PROGRESS_INTERVAL seconds, a line says what is still in progress."""
    import io

    from cosim.runtime.progress import PreparationLines

    monkeypatch.setenv("COSIM_PROGRESS_INTERVAL", "0.2")
    stream = io.StringIO()
    with PreparationLines("cosim export-ssp", stream=stream) as lines:
        lines("Plant.fmu: compiling for aarch64-linux")
        deadline = time.monotonic() + 30
        while "still working" not in stream.getvalue() and time.monotonic() < deadline:
            time.sleep(0.05)
    first, *more = stream.getvalue().splitlines()
    assert first == "cosim export-ssp: Plant.fmu: compiling for aarch64-linux"
    assert more and more[0].startswith("cosim export-ssp: still working on Plant.fmu: compiling for aarch64-linux (")
    quiet = io.StringIO()
    with PreparationLines("cosim x", enabled=False, stream=quiet) as lines:
        lines("nothing")
    assert quiet.getvalue() == ""
