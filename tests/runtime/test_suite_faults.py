"""A suite goes on past runs that hang or crash, its workers die with it, and --resume is not
fooled by a torn results file (real worker processes, the Faulty test FMU)."""

from __future__ import annotations

import signal
import textwrap
import time

import pandas as pd
import pytest
from cosim_process import alive, descendants, run, start, wait_for

from cosim.validate import run_suite


def fault_suite(tmp_path, fmu, timeout: float = 3.0):
    (tmp_path / "base.yaml").write_text(textwrap.dedent(f"""\
        time: {{start: 0, stop: 2, step: 0.01}}
        participants:
          f: {{fmu: "{fmu}", parameters: {{u: 1}}}}
        """))
    suite = tmp_path / "suite.yaml"
    suite.write_text(textwrap.dedent(f"""\
        name: faults
        base: base.yaml
        timeout: {timeout}
        matrix:
          fault:
            - {{label: fine}}
            - {{label: hang, set: {{f.hang_at: 0.5}}}}
            - {{label: segv, set: {{f.segfault_at: 0.5}}}}
            - {{label: exit, set: {{f.exit_at: 0.5}}}}
            - {{label: fine2, set: {{f.u: 1.5}}}}
        criteria:
          - "final(f.y) > 1.9"
        """))
    return suite


def test_hangs_and_crashes_are_that_run_s_error_and_the_suite_goes_on(test_fmus, tmp_path):
    started = time.monotonic()
    result = run_suite(fault_suite(tmp_path, test_fmus["Faulty"]), tmp_path / "out", workers=2)
    assert time.monotonic() - started < 60
    verdicts = {v.run: v for v in result.verdicts}
    assert verdicts["fault=fine"].status == verdicts["fault=fine2"].status == "pass"
    assert {verdicts[r].status for r in ("fault=hang", "fault=segv", "fault=exit")} == {"error"}
    assert verdicts["fault=hang"].message.startswith(
        "RunTimeout: timeout: the run took longer than 3 s; in progress: participant 'f', fmi2DoStep at t = 0.49 s")
    assert "the worker process died during the run (killed by SIGSEGV (segmentation fault))" in \
        verdicts["fault=segv"].message
    # exit() inside the FMU: the worker's own report, the call and time named (not found by a rerun)
    assert verdicts["fault=exit"].message == "ParticipantExited: participant 'f' called exit(3) inside fmi2DoStep " \
                                             "at t = 0.49 s"
    assert (tmp_path / "out" / "junit.xml").exists()
    hang = next(t for t in result.suite.runs if t.label == "fault=hang")
    rows = pd.read_parquet(tmp_path / "out" / "runs" / hang.digest / "results.parquet")
    assert len(rows) == 50  # the timed-out run's rows, handed on by its worker before it ended


@pytest.mark.parametrize("how", ["SIGKILL", "SIGTERM"])
def test_the_workers_die_with_the_suite_process(test_fmus, tmp_path, how):
    suite = fault_suite(tmp_path, test_fmus["Faulty"], timeout=600.0)
    process = start("validate", str(suite), "--out", str(tmp_path / "out"), "--workers", "2", "-q")
    def live_children():  # the workers and multiprocessing's resource tracker
        found = [p for p in descendants(process.pid) if alive(p)]
        return found if len(found) >= 3 else None

    seen = set(wait_for(live_children, what="the workers"))
    time.sleep(2.0)  # a hanging run is in flight (a crashing one may have replaced the pool)
    workers = seen | {p for p in descendants(process.pid) if alive(p)}
    process.send_signal(getattr(signal, how))
    process.communicate(timeout=60)
    assert process.returncode == (-9 if how == "SIGKILL" else 143)
    wait_for(lambda: not any(alive(p) for p in workers), timeout=30, what="the workers and the resource tracker to end")


def test_resume_reruns_a_run_whose_results_file_is_torn(built_fmus, tmp_path):
    (tmp_path / "base.yaml").write_text(f"time: {{start: 0, stop: 1, step: 0.1}}\nparticipants:\n"
                                        f"  plant: {{fmu: '{built_fmus['VehicleLongitudinal']}', parameters: {{u: 1}}}}\n")
    suite = tmp_path / "suite.yaml"
    suite.write_text("name: s\nbase: base.yaml\nmatrix:\n  m: {parameter: plant.m, values: [1000, 2000]}\n"
                     "criteria:\n  - \"final(plant.v) > 0\"\n")
    first = run_suite(suite, tmp_path / "out", workers=0)
    torn = tmp_path / "out" / "runs" / first.suite.runs[0].digest / "results.parquet"
    torn.write_bytes(torn.read_bytes()[: len(torn.read_bytes()) // 2])  # killed while it was written
    second = run_suite(suite, tmp_path / "out", workers=0, resume=True)
    assert (second.executed, second.reused) == (1, 1)
    assert [v.status for v in second.verdicts] == ["pass", "pass"]


def test_an_unreachable_dask_scheduler_is_one_line(built_fmus, tmp_path):
    (tmp_path / "base.yaml").write_text(f"time: {{start: 0, stop: 1, step: 0.1}}\nparticipants:\n"
                                        f"  plant: {{fmu: '{built_fmus['VehicleLongitudinal']}'}}\n")
    (tmp_path / "suite.yaml").write_text("name: s\nbase: base.yaml\ncriteria:\n  - \"final(plant.v) > -1\"\n")
    done = run("validate", str(tmp_path / "suite.yaml"), "--out", str(tmp_path / "out"), "--dask", "tcp://127.0.0.1:9")
    assert done.returncode == 1 and "Traceback" not in done.stderr
    assert "cannot reach the Dask scheduler at 'tcp://127.0.0.1:9'" in done.stderr


def test_negative_workers_are_a_usage_error(tmp_path):
    done = run("validate", "x.yaml", "--out", str(tmp_path), "--workers", "-1")
    assert done.returncode == 2 and "--workers: must be >= 0" in done.stderr
