"""Nothing lost: crashes (segfault, abort, exit), kill -9, disk full, two runs in one folder, broken
pipes and unusable output folders; each in a real ``cosim`` process on real FMUs."""

from __future__ import annotations

import resource
import signal
import subprocess
import textwrap
from pathlib import Path

import pandas as pd
import pytest
from cosim_process import command, run, run_json, running, start, wait_for
from project import ROOT

from cosim.report.results import read_results


def fault_run(tmp_path, fmu, fault: str, at: float = 10.0, formats: str = "[csv]"):
    path = tmp_path / f"{fault}.yaml"
    path.write_text(textwrap.dedent(f"""\
        time: {{start: 0, stop: 20, step: 0.01}}
        output: {{format: {formats}}}
        participants:
          f: {{fmu: "{fmu}", parameters: {{{fault}: {at}, u: 1}}}}
        """))
    return path


@pytest.mark.parametrize("fault, phrase", [
    ("segfault_at", "cosim run: the run's process was killed by SIGSEGV (segmentation fault) in participant 'f', "
                    "fmi2DoStep"),
    ("abort_at", "cosim run: the run's process was killed by SIGABRT (aborted) in participant 'f', fmi2DoStep"),
    ("exit_at", "cosim: participant 'f' called exit(3) inside fmi2DoStep"),  # the child says it itself
])
def test_isolate_reports_how_the_process_died_and_keeps_the_rows(test_fmus, tmp_path, fault, phrase):
    out = tmp_path / "out"
    done = run("run", str(fault_run(tmp_path, test_fmus["Faulty"], fault, formats="[csv, parquet]")),
               "--out", str(out), "-q", "--isolate")
    assert done.returncode == 1
    assert phrase in done.stderr
    assert "in step 1000 of 2000 (from t = 9.99 s), before the run ended" in done.stderr
    meta = run_json(out)
    assert meta["status"] == "crashed"
    crash = meta["crash"]
    assert crash["steps_completed"] == 999 and crash["time"] == pytest.approx(9.99)
    assert (crash["participant"], crash["function"]) == ("f", "fmi2DoStep")
    if fault != "exit_at":
        assert crash["signal"] == {"segfault_at": "SIGSEGV", "abort_at": "SIGABRT"}[fault]
        assert any("fmi2DoStep of participant 'f'" in line for line in crash["fault_dump"])
    else:
        assert (crash["exit_function"], crash["exit_status"]) == ("exit", 3)
    # Chunks of 500 rows reach the disk as they fill: rows 0..999 are there (the last partial chunk
    # of a killed process is not); the Parquet parts are merged by the parent.
    csv = pd.read_csv(out / "results.csv")
    parquet = pd.read_parquet(out / "results.parquet")
    assert len(csv) == len(parquet) == 1000
    assert csv["time"].iloc[-1] == pytest.approx(9.99)
    assert not (out / "results.parquet.parts").exists()


def test_without_isolate_a_segfault_still_names_the_participant_and_call(test_fmus, tmp_path):
    out = tmp_path / "out"
    done = run("run", str(fault_run(tmp_path, test_fmus["Faulty"], "segfault_at")), "--out", str(out), "-q")
    assert done.returncode == -signal.SIGSEGV
    assert "Fatal Python error: Segmentation fault" in done.stderr
    assert "in fmi2DoStep of participant 'f'" in done.stderr
    assert run_json(out)["status"] == "running"  # the process could write nothing more


def test_parquet_alone_survives_kill_9(test_fmus, tmp_path):
    """results.parquet of a killed run would have no footer; its parts folder has every full chunk."""
    out = tmp_path / "out"
    process = start("run", str(fault_run(tmp_path, test_fmus["Faulty"], "hang_at", formats="[parquet]")),
                    "--out", str(out), "-q")
    parts = out / "results.parquet.parts"
    wait_for(lambda: running(out) and len(list(parts.glob("part-*.parquet"))) == 2, what="two chunks on disk")
    process.kill()
    process.communicate(timeout=30)
    assert not (out / "results.parquet").exists()
    frame = pd.read_parquet(parts)  # pandas reads the folder as one table
    assert len(frame) == 1000 and list(frame.columns) == ["time", "f.y"]
    assert frame["time"].is_monotonic_increasing and frame["time"].iloc[-1] == pytest.approx(9.99)
    assert read_results(out).equals(frame)


def test_a_second_run_into_the_same_folder_fails_at_once_naming_the_first(test_fmus, tmp_path):
    out = tmp_path / "out"
    first = start("run", str(fault_run(tmp_path, test_fmus["Faulty"], "hang_at", at=0.5)), "--out", str(out), "-q")
    try:
        wait_for(lambda: running(out), what="the first run")
        second = run("run", str(fault_run(tmp_path, test_fmus["Faulty"], "fail_at", at=100)), "--out", str(out), "-q")
        assert second.returncode == 1
        assert f"results folder {out} is in use by another cosim process (pid {first.pid}, run started" in second.stderr
        assert run_json(out)["status"] == "running"  # the first run's files are untouched
    finally:
        first.kill()
        first.communicate(timeout=30)
    again = run("run", str(fault_run(tmp_path, test_fmus["Faulty"], "fail_at", at=100)), "--out", str(out), "-q")
    assert again.returncode == 0, again.stderr  # the kernel released the lock of the killed run
    assert run_json(out)["status"] == "ok"


FILE_LIMIT = 300_000  # bytes: above every file of the FMU, below the results of the run


def _limit_file_size():
    resource.setrlimit(resource.RLIMIT_FSIZE, (FILE_LIMIT, FILE_LIMIT))
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # writes past the limit fail with EFBIG instead


def _run_on_a_full_disk(fmu, tmp_path, formats: str = "[csv]") -> tuple[subprocess.CompletedProcess, Path]:
    """A 20,000-step run under RLIMIT_FSIZE (every write past 300 kB fails, as on a full disk:
    EFBIG for ENOSPC); the finished process and the results folder."""
    out = tmp_path / "out"
    path = tmp_path / "run.yaml"
    path.write_text(f"time: {{start: 0, stop: 200, step: 0.01}}\noutput: {{format: {formats}}}\nparticipants:\n"
                    f"  plant: {{fmu: '{fmu}', parameters: {{u: 0.1}}}}\n")
    done = subprocess.run(command("run", str(path), "--out", str(out), "-q"), capture_output=True, text=True,
                          cwd=ROOT, preexec_fn=_limit_file_size, timeout=120)
    return done, out


def test_a_full_disk_fails_the_run_cleanly_and_leaves_no_torn_line(built_fmus, tmp_path):
    done, out = _run_on_a_full_disk(built_fmus["VehicleLongitudinal"], tmp_path)
    assert done.returncode == 1
    assert f"cannot write {out / 'results.csv'}: File too large" in done.stderr
    meta = run_json(out)
    assert meta["status"] == "failed" and meta["error"]["type"] == "ResultsWriteError"
    text = (out / "results.csv").read_text()
    assert text.endswith("\n") and len({len(line.split(",")) for line in text.splitlines()}) == 1  # no torn row
    rows = len(pd.read_csv(out / "results.csv"))
    assert rows % 500 == 0 and 0 < rows < 20001  # whole chunks only, and the run did not end
    assert (out / "results.csv").stat().st_size <= FILE_LIMIT
    assert not list(out.glob("*.tmp"))


def test_after_a_full_disk_run_json_counts_what_reached_each_file(built_fmus, tmp_path):
    """CSV and Parquet filled to different points (the CSV file outgrows the limit first; the Parquet
    chunks are files of their own, whose merge then fails): run.json lists the files that are there
    and the rows each holds, never more than the disk has."""
    done, out = _run_on_a_full_disk(built_fmus["VehicleLongitudinal"], tmp_path, "[csv, parquet]")
    assert done.returncode == 1
    meta = run_json(out)
    csv_rows = len(pd.read_csv(out / "results.csv"))
    on_disk = {"results.csv": csv_rows}
    parts = out / "results.parquet.parts"
    if parts.is_dir():
        on_disk["results.parquet.parts"] = len(pd.read_parquet(parts))
    else:
        on_disk["results.parquet"] = len(pd.read_parquet(out / "results.parquet"))
    assert meta["results"] == list(on_disk)  # only files that exist
    assert meta["rows_recorded"] == min(on_disk.values()) == csv_rows
    assert meta["rows_in_files"] == on_disk and len(set(on_disk.values())) == 2
    assert meta["steps_completed"] >= max(on_disk.values()) - 1 and not meta["results_complete"]


def test_a_terminal_that_cannot_show_a_name_gets_escapes_not_a_traceback(built_fmus, tmp_path):
    """PYTHONIOENCODING=ascii: the summary line (stdout) of a run named in Swedish, and an error line
    (stderr) naming a unicode path, are printed with escapes; the exit codes say what happened."""
    import os

    path = tmp_path / "lång.yaml"
    path.write_text(f"name: lång-körning\ntime: {{stop: 1, step: 0.1}}\nparticipants:\n"
                    f"  plant: {{fmu: '{built_fmus['VehicleLongitudinal']}'}}\n")
    env = {**os.environ, "PYTHONIOENCODING": "ascii"}
    done = run("run", str(path), "--out", str(tmp_path / "out"), env=env)
    assert done.returncode == 0, done.stderr
    assert "l\\xe5ng-k\\xf6rning: 10 steps" in done.stdout and "Traceback" not in done.stderr
    missing = run("run", str(tmp_path / "saknas-ö.yaml"), env=env)
    assert missing.returncode == 1 and "saknas-\\xf6.yaml" in missing.stderr and "Traceback" not in missing.stderr


def test_too_little_memory_is_one_line(tmp_path):
    """``ulimit -v 150000``: numpy cannot even be imported; one line, exit code 1."""
    def limit_memory():
        resource.setrlimit(resource.RLIMIT_AS, (150_000 * 1024, 150_000 * 1024))

    done = subprocess.run(command("run", str(ROOT / "scenarios" / "demo_pi_speed.yaml"), "--out", str(tmp_path / "o")),
                          capture_output=True, text=True, cwd=ROOT, preexec_fn=limit_memory, timeout=120)
    assert done.returncode == 1
    assert done.stderr == "cosim run: error: out of memory (the address-space limit, ulimit -v, is 150000 kB)\n"


@pytest.mark.parametrize("kind", ["a file", "under a file"])
def test_an_unusable_results_folder_is_one_line(built_fmus, tmp_path, kind):
    target = tmp_path / "taken"
    target.write_text("not a folder")
    out = target if kind == "a file" else target / "sub"
    done = run("run", str(ROOT / "scenarios" / "demo_pi_speed.yaml"), "--out", str(out), "-q")
    assert done.returncode == 1
    assert done.stderr.count("\n") == 1 and "Traceback" not in done.stderr
    assert f"cannot write {out}:" in done.stderr


def test_a_closed_pipe_ends_a_command_quietly(built_fmus):
    """``cosim inspect X | head -1``: the reader goes away; no BrokenPipeError traceback."""
    process = subprocess.Popen(command("inspect", str(built_fmus["BicycleNonlinear"]), "--all"),
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=ROOT)
    process.stdout.readline()
    process.stdout.close()  # as head does after its line
    _, stderr = process.communicate(timeout=60)
    assert process.returncode in (0, 1) and b"Traceback" not in stderr and b"BrokenPipe" not in stderr


def test_a_run_file_that_is_a_device_or_not_text_is_refused(tmp_path):
    done = run("check", "/dev/zero")
    assert done.returncode == 1 and "/dev/zero: not a regular file" in done.stderr
    binary = tmp_path / "binary.yaml"
    binary.write_bytes(b"time: \xff\xfe\n")
    done = run("check", str(binary))
    assert done.returncode == 1 and "not UTF-8 text" in done.stderr and "Traceback" not in done.stderr


def test_plot_of_a_file_that_is_not_results_is_one_line(tmp_path):
    bad = tmp_path / "results.csv"
    bad.write_bytes(b"time,a\n0,\xff\xfe\n")
    done = run("plot", str(bad))
    assert done.returncode == 1 and "is not UTF-8 text" in done.stderr and "Traceback" not in done.stderr


def test_export_and_validate_into_an_unusable_place_are_one_line(built_fmus, tmp_path):
    taken = tmp_path / "taken"
    taken.write_text("a file")
    done = run("export-ssp", str(ROOT / "scenarios" / "demo_pi_speed.yaml"), str(taken / "x.ssp"))
    assert done.returncode == 1 and "Traceback" not in done.stderr and str(taken) in done.stderr
    done = run("validate", str(ROOT / "scenarios" / "validate_longitudinal.yaml"), "--out", str(taken), "-q")
    assert done.returncode == 1 and "Traceback" not in done.stderr
    assert f"cannot write {taken}: it is a file, not a folder" in done.stderr
