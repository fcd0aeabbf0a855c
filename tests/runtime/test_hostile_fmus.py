"""FMUs that end the process or hang inside an FMI call: our plant rebuilt with code injected into
every FMI function (tests/support/hostile_fmus.py), each case in a real ``cosim`` process.

What must hold: an ``exit()`` / ``_exit()`` inside any FMI call never looks like success (exit
code 1, run.json ``crashed`` with the participant, the call and the exact step); the rows are on
disk before terminate and free are called, so a crash there keeps them all and says so; the
isolated run counts steps exactly also in the compiled loop; ``cosim check`` ends within the run
file's timeouts.
"""

from __future__ import annotations

import signal
import subprocess
import textwrap
import time

import pandas as pd
import pytest
from cosim_process import command, run_json
from hostile_fmus import hostile_env
from project import ROOT

STEPS = 2000  # 2001 rows: four full chunks of 500 and a last partial one of a single row


def plant_run(tmp_path, fmu, extra: str = "") -> str:
    path = tmp_path / "hostile.yaml"
    path.write_text(textwrap.dedent(f"""\
        kind: run
        name: hostile
        time: {{start: 0, stop: {STEPS / 10:g}, step: 0.1}}
        output: {{format: [csv, parquet]}}
        participants:
          plant: {{fmu: "{fmu}", parameters: {{m: 1500.0, v0: 15.0}}}}
          road:
            source:
              u: {{profile: constant, value: 0.1}}
        connections:
          - {{from: road.u, to: plant.u}}
        record: [plant.v, plant.x]
        """) + extra)
    return str(path)


def cosim(spec: str | None, *args: str, loop: str = "auto", timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run(command(*args), capture_output=True, text=True, timeout=timeout, cwd=ROOT,
                          env=hostile_env(spec, COSIM_LOOP=loop))


def rows_on_disk(out) -> tuple[int, int]:
    return len(pd.read_csv(out / "results.csv")), len(pd.read_parquet(out / "results.parquet"))


@pytest.mark.parametrize("version, spec, loop, function, done", [
    ("fmi2", "fmi2DoStep exit 0 750", "auto", "fmi2DoStep", 749),
    ("fmi2", "fmi2DoStep exit 0 750", "python", "fmi2DoStep", 749),
    ("fmi2", "fmi2DoStep _exit 0 750", "auto", "fmi2DoStep", 749),
    ("fmi2", "fmi2GetReal quick_exit 7 1200", "auto", "fmi2GetReal (outputs)", None),  # also called while initialising
    ("fmi3", "fmi3DoStep _exit 0 1001", "auto", "fmi3DoStep", 1000),
])
def test_an_exit_inside_a_call_is_a_crash_that_keeps_every_row(hostile_fmus, tmp_path, version, spec, loop, function,
                                                                done):
    out = tmp_path / "out"
    ended = cosim(spec, "run", plant_run(tmp_path, hostile_fmus[version]), "--out", str(out), "-q", loop=loop)
    assert ended.returncode == 1, ended.stderr
    meta = run_json(out)
    if done is None:  # the 1200th getter call: a few more are made while initialising
        done = meta["steps_completed"]
        assert 1190 < done < 1200
    exit_function, status = spec.split()[1:3]
    assert f"cosim: participant 'plant' called {exit_function}({status}) inside {function} in step {done + 1} of " \
           f"{STEPS}" in ended.stderr
    assert f"results so far in {out}" in ended.stderr
    assert meta["status"] == "crashed" and meta["steps_completed"] == done  # the n-th doStep is in step n
    assert meta["crash"]["participant"] == "plant" and meta["crash"]["function"] == function
    assert (meta["crash"]["exit_function"], meta["crash"]["exit_status"]) == (exit_function, int(status))
    assert meta["rows_recorded"] == done + 1 and not meta["results_complete"]
    assert rows_on_disk(out) == (done + 1, done + 1)  # the partial chunk too, in both files


def test_an_exit_while_instantiating_is_reported_before_the_first_step(hostile_fmus, tmp_path):
    out = tmp_path / "out"
    ended = cosim("fmi2Instantiate exit 0", "run", plant_run(tmp_path, hostile_fmus["fmi2"]), "--out", str(out))
    assert ended.returncode == 1
    assert "called exit(0) inside fmi2Instantiate before its first step" in ended.stderr
    meta = run_json(out)
    assert meta["status"] == "crashed" and meta["crash"]["function"] == "fmi2Instantiate"
    assert meta["steps_completed"] == 0 and meta["crash"]["time"] is None


def test_an_exit_in_cosim_check_is_a_failure(hostile_fmus, tmp_path):
    ended = cosim("fmi3InstantiateCoSimulation _exit 0", "check", plant_run(tmp_path, hostile_fmus["fmi3"]))
    assert ended.returncode == 1
    assert "participant 'plant' called _exit(0) inside fmi3InstantiateCoSimulation" in ended.stderr


@pytest.mark.parametrize("version, spec", [
    ("fmi2", "fmi2FreeInstance exit 0"),
    ("fmi2", "fmi2Terminate exit 0"),
    ("fmi3", "fmi3Terminate _exit 0"),
    ("fmi3", "fmi3FreeInstance exit 4"),
])
def test_an_exit_in_terminate_or_free_keeps_every_row_and_says_they_are_complete(hostile_fmus, tmp_path, version,
                                                                                 spec):
    out = tmp_path / "out"
    ended = cosim(spec, "run", plant_run(tmp_path, hostile_fmus[version]), "--out", str(out), "-q")
    assert ended.returncode == 1
    function = spec.split()[0]
    assert f"inside {function} after the last step ({STEPS} of {STEPS}), while the participants were terminated" \
        in ended.stderr
    meta = run_json(out)
    assert meta["status"] == "crashed" and meta["crash"]["function"] == function
    assert meta["steps_completed"] == STEPS and meta["rows_recorded"] == STEPS + 1 and meta["results_complete"]
    assert rows_on_disk(out) == (STEPS + 1, STEPS + 1)


@pytest.mark.parametrize("version, function", [("fmi2", "fmi2Terminate"), ("fmi3", "fmi3FreeInstance")])
def test_a_segfault_in_terminate_or_free_keeps_every_row(hostile_fmus, tmp_path, version, function):
    """Without --isolate the process dies (the signal is its exit status), run.json has every step and
    row counted and says where it stood; with --isolate the parent completes it as a crash there."""
    out = tmp_path / "out"
    ended = cosim(f"{function} segfault", "run", plant_run(tmp_path, hostile_fmus[version]), "--out", str(out), "-q")
    assert ended.returncode == -signal.SIGSEGV
    meta = run_json(out)
    assert (meta["status"], meta["phase"]) == ("running", "terminate")
    assert meta["steps_completed"] == STEPS and meta["rows_recorded"] == STEPS + 1 and meta["results_complete"]
    assert rows_on_disk(out) == (STEPS + 1, STEPS + 1)

    isolated = cosim(f"{function} segfault", "run", plant_run(tmp_path, hostile_fmus[version]), "--out", str(out),
                     "-q", "--isolate")
    assert isolated.returncode == 1
    assert f"was killed by SIGSEGV (segmentation fault) in participant 'plant', {function} after the last step " \
           f"({STEPS} of {STEPS}), while the participants were terminated; every row is in {out}" in isolated.stderr
    meta = run_json(out)
    assert meta["status"] == "crashed" and meta["crash"]["function"] == function and meta["results_complete"]
    assert rows_on_disk(out) == (STEPS + 1, STEPS + 1)


@pytest.mark.parametrize("loop", ["auto", "python"])
def test_isolate_names_the_exact_step_in_either_loop(hostile_fmus, tmp_path, loop):
    """The compiled loop returns to Python once per chunk of 500 steps; the isolated run's record
    is still exact: a segfault in the 750th doStep is in step 750."""
    out = tmp_path / "out"
    ended = cosim("fmi2DoStep segfault 0 750", "run", plant_run(tmp_path, hostile_fmus["fmi2"]), "--out", str(out),
                  "-q", "--isolate", loop=loop)
    assert ended.returncode == 1
    assert "was killed by SIGSEGV (segmentation fault) in participant 'plant', fmi2DoStep in step 750 of 2000 " \
           "(from t = 74.9 s), before the run ended" in ended.stderr
    crash = run_json(out)["crash"]
    assert crash["steps_completed"] == 749 and crash["function"] == "fmi2DoStep"
    assert rows_on_disk(out)[0] == 500  # the full chunk; the partial one died with the process


@pytest.mark.parametrize("spec, options, limit", [
    ("fmi2Instantiate hang", (), "one call took longer than 2 s"),          # the run file's timeout: {call: 2}
    ("fmi2EnterInitializationMode hang", (), "one call took longer than 2 s"),
    ("fmi2ExitInitializationMode sleep 30", ("--call-timeout", "1"), "one call took longer than 1 s"),
    ("fmi2Instantiate hang", ("--timeout", "1.5"), "the run took longer than 1.5 s"),
])
def test_check_ends_within_the_timeouts(hostile_fmus, tmp_path, spec, options, limit):
    run_file = plant_run(tmp_path, hostile_fmus["fmi2"], "timeout: {run: 30, call: 2}\n")
    started = time.monotonic()
    ended = cosim(spec, "check", run_file, *options, timeout=60)
    assert time.monotonic() - started < 20
    assert ended.returncode == 1
    assert f"timeout: {limit} (initialising the participants); in progress: participant 'plant'" in ended.stderr
    assert spec.split()[0] in ended.stderr


def test_a_child_the_fmu_forks_exits_as_the_fmu_asked(hostile_fmus, tmp_path):
    """fork() and _exit(127) in the child (what an exec that failed does): the child's exit is the
    FMU's business, not a crash of the run (the FMU aborts if its child did not end with 127)."""
    out = tmp_path / "out"
    ended = cosim("fmi2DoStep fork_exit 127 10", "run", plant_run(tmp_path, hostile_fmus["fmi2"]), "--out", str(out),
                  "-q")
    assert ended.returncode == 0, ended.stderr
    assert "called _exit" not in ended.stderr
    meta = run_json(out)
    assert meta["status"] == "ok" and meta["rows_recorded"] == STEPS + 1
    assert rows_on_disk(out) == (STEPS + 1, STEPS + 1)  # no row twice: the child wrote nothing


@pytest.mark.parametrize("signum, code", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_a_signal_stops_the_compiled_loop_at_the_next_step(hostile_fmus, tmp_path, signum, code):
    """Every doStep takes a second: a chunk of 500 steps would outlast the guard's grace. The
    signal stops the loop before its next step; the run ends as interrupted with its FMUs
    terminated and freed, not by the hard stop."""
    import subprocess as sp

    from cosim_process import running, wait_for

    out = tmp_path / "out"
    process = sp.Popen(command("run", plant_run(tmp_path, hostile_fmus["fmi2"]), "--out", str(out), "-q"),
                       stdout=sp.PIPE, stderr=sp.PIPE, text=True, cwd=ROOT,
                       env=hostile_env("fmi2DoStep sleep 1 3", COSIM_LOOP="compiled"))
    wait_for(lambda: running(out), what="the run to start")
    time.sleep(3.5)
    process.send_signal(signum)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == code, stderr
    meta = run_json(out)
    assert meta["status"] == "interrupted" and "stopped" not in meta  # ended by the run, not the hard stop
    assert meta["loop"]["engine"] == "compiled" and 2 <= meta["steps_completed"] <= 8
    assert meta["rows_recorded"] == meta["steps_completed"] + 1
