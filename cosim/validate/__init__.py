"""``cosim validate``: run a controller against many plants and give verdicts CI can trust.

:func:`run_suite` expands a suite (:mod:`.suite`), checks every run before any is executed,
executes them (:mod:`.execute`: local processes or Dask), stores each run's results under
``OUT/runs/<hash>/`` (``results.parquet``, ``run.json``), evaluates the criteria
(:mod:`.criteria`) and writes ``junit.xml``, ``summary.md``, ``report.html`` and
``verdicts.csv`` (:mod:`.report`). The exit code of ``cosim validate`` is 1 when any criterion
fails or any run errors.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from cosim.description.run import Limits
from cosim.documents.outputs import (
    make_folder,
    open_new,
    refuse_link,
    replace_bytes,
    replace_text,
    write_text,
)
from cosim.runtime.guard import InterruptOnSignals
from cosim.runtime.lock import OutputLock
from cosim.validate.baseline import (
    Baseline,
    BaselineError,
    BaselineWriter,
    RunComparison,
    worst_excess,
)
from cosim.validate.criteria import evaluate
from cosim.validate.execute import (
    DaskCluster,
    LocalWorkers,
    RunOutcome,
    pool_size,
    run_dask,
    run_in_process,
    run_local,
    warm_modules,
)
from cosim.validate.owner import claim_folder, refuse_foreign
from cosim.validate.report import (
    Verdict,
    counts,
    markdown_summary,
    verdicts_for,
    write_html,
    write_junit,
)
from cosim.validate.suite import RunTask, Suite, check_suite, checked_tasks, load_suite

__all__ = ["SuiteResult", "run_suite", "load_suite", "check_suite"]


@dataclass
class SuiteResult:
    suite: Suite
    verdicts: list[Verdict]
    out: Path
    elapsed: float
    executed: int
    reused: int

    @property
    def passed(self) -> bool:
        c = counts(self.verdicts)
        return c["fail"] == 0 and c["error"] == 0

    def summary(self) -> str:
        """The line ``cosim validate`` prints at the end: runs, verdicts, time, where the reports are."""
        c = counts(self.verdicts)
        return (f"{self.suite.name}: {len(self.suite.runs)} runs ({self.executed} executed, {self.reused} reused), "
                f"{c['pass']} passed, {c['fail']} failed, {c['error']} errors in {self.elapsed:.1f} s -> "
                f"{self.out}/ (junit.xml, summary.md, report.html)")

    def failure(self) -> str | None:
        """Why the suite did not pass (None when it did): the counts and the first verdict that is no pass."""
        if self.passed:
            return None
        c = counts(self.verdicts)
        first = next(v for v in self.verdicts if v.status != "pass")
        return (f"{c['fail']} criteria failed and {c['error']} errored; first: {first.run}: {first.criterion}: "
                f"{first.message}")


def _run_dir(out: Path, task: RunTask) -> Path:
    return out / "runs" / task.digest


def _store(out: Path, task: RunTask, outcome: RunOutcome) -> None:
    folder = make_folder(_run_dir(out, task), inside=out)  # no link at runs/ or runs/<digest>/, nor at a file
    if outcome.results is not None:
        replace_bytes(folder / "results.parquet", outcome.results)
    record = {"label": task.label, "axes": dict(task.axes), "digest": task.digest, "status": outcome.status,
              "error": outcome.error, "worker": outcome.worker, "overrides": task.overrides,
              "fmus": task.fmus, "connects": task.connects, "run_file": task.run_file,
              "metadata": outcome.metadata}
    replace_text(folder / "run.json", json.dumps(record, indent=2, default=str) + "\n")


def _load_stored(out: Path, task: RunTask) -> RunOutcome | None:
    folder = _run_dir(out, task)
    try:
        record = json.loads((folder / "run.json").read_text())
    except (OSError, ValueError):
        return None
    if record.get("digest") != task.digest or record.get("status") not in ("ok", "failed", "crashed", "timeout"):
        return None
    results = folder / "results.parquet"
    if record["status"] == "ok" and not _readable_parquet(results):
        return None  # missing or truncated (a kill while it was written): not done
    return RunOutcome(task.digest, task.label, record["status"], record.get("error"), record.get("metadata", {}),
                      results.read_bytes() if results.exists() else None, record.get("worker", ""))


def _readable_parquet(path: Path) -> bool:
    import pyarrow.parquet as pq

    try:
        pq.read_metadata(path)
        return True
    except Exception:  # noqa: BLE001 - pyarrow raises ArrowInvalid (or OSError) for a torn file
        return False


def run_suite(path: Path | str, out: Path | str, workers: int = 2, dask: str | None = None,
              resume: bool = False, progress: bool = False, limits: Limits | None = None,
              overrides: dict[str, dict[str, Any]] | None = None, save_baseline: Path | str | None = None,
              baseline: Path | str | None = None) -> SuiteResult:
    """Run a validation suite; see the module docstring. Raises ConfigError before any run, and
    OutputBusyError if another process writes into ``out``. ``limits``: timeouts that override
    the suite's (``cosim validate --timeout``); ``overrides``: parameters set in every run
    (``cosim validate --set``); ``save_baseline``: a folder to store each run's results in as a
    baseline; ``baseline``: such a folder to compare each run against (:mod:`.baseline`; a
    folder that holds no baseline is a BaselineError before any run; ``out`` or ``save_baseline``
    holding another suite's results or baseline a ForeignFolderError, :mod:`.owner`). ``workers``: local processes
    (or the LocalCluster's workers of ``dask="local"``), never more than the runs nor
    :data:`~cosim.validate.execute.WORKERS_PER_CPU` per CPU (:func:`~cosim.validate.execute.pool_size`;
    ValueError outside ``[0, MAX_WORKERS]``)."""
    started = time.perf_counter()
    suite = load_suite(path, overrides, progress=progress)  # a large matrix shows its expansion
    workers = pool_size(workers, len(suite.runs))
    if baseline is not None and save_baseline is not None and Path(baseline).resolve() == Path(save_baseline).resolve():
        raise BaselineError(f"--baseline and --save-baseline name the same folder {baseline}: each run would be "
                            "compared with itself; save the new baseline elsewhere")
    reference = Baseline(baseline) if baseline is not None else None
    refuse_foreign(out, suite, "results", "--out")  # before a worker starts; again under the lock
    if save_baseline is not None:
        refuse_foreign(save_baseline, suite, "baseline", "--save-baseline")
    if limits is not None:
        def override(own: Limits) -> Limits:
            return Limits(limits.run_timeout or own.run_timeout, limits.call_timeout or own.call_timeout,
                          own.confirm_large)

        suite = replace(suite, runs=tuple(replace(t, limits=override(t.limits)) for t in suite.runs),
                        limits=override(suite.limits))
    # The local workers start now, so that their start (a fresh interpreter, the imports) overlaps
    # the checking of every run below.
    pool = LocalWorkers(workers, warm_modules(suite.runs)) if not dask and workers > 0 else None
    if dask:
        pool = DaskCluster(dask, workers, warm_modules(suite.runs))
    failed = True
    try:
        if not isinstance(pool, LocalWorkers):
            check_suite(suite, progress)  # else checked run by run while the first runs go (_run_checked_suite)
        out = Path(out)
        with OutputLock(out, "validate"):
            claim_folder(out, suite, "results", "--out")  # another suite's folder: refused, never mixed
            writer = None
            if save_baseline is not None:
                from cosim.runner import package_versions

                writer = BaselineWriter(save_baseline, suite, package_versions())
            result = _run_checked_suite(suite, out, workers, dask, resume, progress, started, pool,
                                        _Baselines(writer, reference))
            if writer is not None:
                writer.close()
        failed = False
        return result
    finally:
        if isinstance(pool, DaskCluster):
            pool.close()
        elif pool is not None:
            pool.close(kill=failed)


@dataclass
class _Baselines:
    """What the suite does with baselines: write one (``writer``), compare against one (``reference``)."""

    writer: BaselineWriter | None = None
    reference: Baseline | None = None
    comparisons: dict[str, RunComparison] = field(default_factory=dict)

    def judge(self, suite: Suite, task: RunTask, outcome: RunOutcome, frame, wall: float) -> list[Verdict]:
        if self.reference is None and self.writer is None:
            return []
        if frame is not None and self.writer is not None:
            self.writer.add(task, frame, outcome.metadata)  # its signals are checked with the suite
        if self.reference is None:
            return []
        if frame is None:
            reason = f"{(outcome.error or {}).get('type', 'Error')}: {(outcome.error or {}).get('message', '')}"
            return [Verdict(task.label, task.digest, "baseline", "error", None, reason, wall)]
        comparison = self.reference.compare(task.label, task.digest, frame, suite.baseline.tolerance)
        if comparison.status == "fail":  # kept for the report's overlay; a passing one needs no frame
            self.comparisons[task.label] = comparison
        return [Verdict(task.label, task.digest, "baseline", comparison.status, worst_excess(comparison),
                        comparison.message, wall)]


def _run_checked_suite(suite: Suite, out: Path, workers: int, dask: str | None, resume: bool, progress: bool,
                       started: float, pool: LocalWorkers | DaskCluster | None = None,
                       baselines: _Baselines | None = None) -> SuiteResult:
    baselines = baselines or _Baselines()
    make_folder(out / "runs", inside=out)
    for name in REPORT_FILES:  # refused before any run rather than after all of them
        refuse_link(out / name)
    outcomes: dict[str, RunOutcome] = {}
    todo: list[RunTask] = []
    for task in suite.runs:
        stored = _load_stored(out, task) if resume else None
        if stored is not None:
            outcomes[task.label] = stored
        else:
            todo.append(task)
    reused = len(outcomes)
    by_label = {t.label: t for t in suite.runs}
    bar = _progress(len(todo), suite.name, progress)

    verdicts_of: dict[str, list[Verdict]] = {}
    frames: dict[str, Any] = {}  # of the runs with a failed criterion: the report plots them

    def judge(task: RunTask, outcome: RunOutcome) -> None:
        """The verdicts of one run, as soon as its outcome is in (while the others still run)."""
        wall = float(outcome.metadata.get("wall_time_s", 0.0) or 0.0)
        criteria = tuple(c for c in suite.criteria if c.applies_to(task.axes))
        if outcome.status == "ok":
            frame = outcome.frame()
            frame.attrs["units"] = outcome.metadata.get("units", {})
            results = [evaluate(c, frame) for c in criteria]
            verdicts = verdicts_for(task.label, task.digest, criteria, results, None, wall)
            verdicts += baselines.judge(suite, task, outcome, frame, wall)
            if any(v.status == "fail" for v in verdicts):
                frames[task.label] = frame
        else:
            verdicts = verdicts_for(task.label, task.digest, criteria, None, outcome.error, wall)
            verdicts += baselines.judge(suite, task, outcome, None, wall)
            partial = _partial_frame(outcome)
            if partial is not None:  # the report plots what the run recorded before it failed
                partial.attrs["units"] = outcome.metadata.get("units", {})
                frames[task.label] = partial
        verdicts_of[task.label] = verdicts

    held: list[RunOutcome] = []  # outcomes that arrive before the whole suite is checked
    checked = [not isinstance(pool, LocalWorkers)]

    def keep(outcome: RunOutcome) -> None:
        _store(out, by_label[outcome.label], outcome)
        outcomes[outcome.label] = outcome
        judge(by_label[outcome.label], outcome)
        if bar is not None:  # a run's line once its verdicts are in
            bar.finished(outcome.label, _outcome_line(outcome, verdicts_of.get(outcome.label)))

    def on_outcome(outcome: RunOutcome) -> None:
        if checked[0]:
            keep(outcome)
        else:  # nothing is written before every run of the suite has passed its check
            held.append(outcome)

    def all_checked() -> None:
        checked[0] = True
        for outcome in held:
            keep(outcome)
        held.clear()

    try:
        with InterruptOnSignals():  # SIGTERM / SIGHUP end the workers as Ctrl-C does
            if dask:
                run_dask(todo, pool if isinstance(pool, DaskCluster) else dask, workers, on_outcome, suite.results_url)
            elif workers <= 0:
                run_in_process(todo, on_outcome)
            else:
                # The runs start as soon as each is checked; a problem in any run of the suite
                # still ends it with ConfigError before any result is written.
                wanted = {t.label for t in todo}
                run_local(checked_tasks(suite, wanted, all_checked, progress), workers, on_outcome, pool)
                if not checked[0]:  # no run to do (all reused): the check still has to pass
                    check_suite(suite, progress)
    finally:
        if bar is not None:
            bar.close()
    verdicts: list[Verdict] = []
    for task in suite.runs:  # in the suite's order, whatever order the runs ended in
        if task.label not in verdicts_of:  # reused from an earlier run of the suite (--resume)
            judge(task, outcomes[task.label])
        verdicts.extend(verdicts_of[task.label])
    elapsed = time.perf_counter() - started
    _write_reports(out, suite, verdicts, frames, elapsed, len(todo), reused, baselines)
    return SuiteResult(suite, verdicts, out, elapsed, len(todo), reused)


REPORT_FILES = ("junit.xml", "summary.md", "report.html", "verdicts.csv")  # a suite's reports in its folder


def _write_reports(out: Path, suite: Suite, verdicts: list[Verdict], frames: dict[str, Any], elapsed: float,
                   executed: int, reused: int, baselines: _Baselines) -> None:
    import pandas as pd

    write_junit(out / "junit.xml", suite.name, verdicts, elapsed)
    note = None
    if baselines.reference is not None:
        t = suite.baseline.tolerance
        note = (f"each run against its baseline in `{baselines.reference.folder}` (saved with cosim "
                f"{baselines.reference.index.get('versions', {}).get('cosim', '?')}), band rel {t.rel:g}, "
                f"abs {t.abs:g}, time {t.time:g} s")
    summary = markdown_summary(suite.name, suite.criteria, verdicts, elapsed, executed, reused, note)
    write_text(out / "summary.md", summary)
    write_html(out / "report.html", summary, suite.name, suite.criteria, verdicts, frames,
               baselines.comparisons if baselines.reference is not None else None)
    with open_new(out / "verdicts.csv", newline="") as stream:
        pd.DataFrame([v.as_dict() for v in verdicts]).to_csv(stream, index=False)


def _partial_frame(outcome: RunOutcome):
    """The rows a failed run recorded (None when there are none or they cannot be read)."""
    try:
        frame = outcome.frame()
    except Exception:  # noqa: BLE001 - a torn Parquet of a crashed worker: no plot, the verdict stands
        return None
    return frame if frame is not None and len(frame) else None


def _outcome_line(outcome: RunOutcome, verdicts: list[Verdict] | None) -> str:
    wall = float(outcome.metadata.get("wall_time_s", 0.0) or 0.0)
    if outcome.status != "ok":
        return f"{outcome.status} ({(outcome.error or {}).get('type', 'error')}), {wall:.1f} s"
    if verdicts is None:
        return f"done, {wall:.1f} s"
    failed = [v.criterion for v in verdicts if v.status == "fail"]
    errors = [v.criterion for v in verdicts if v.status == "error"]
    words = ([f"FAIL ({', '.join(failed)})"] if failed else []) + ([f"ERROR ({', '.join(errors)})"] if errors else [])
    return (" ".join(words) or "pass") + f", {wall:.1f} s"


def _progress(total: int, label: str, enabled: bool):
    """A bar on a terminal; in a log, one line per finished run (:mod:`cosim.runtime.progress`)."""
    if not enabled or total == 0:
        return None
    from cosim.runtime.progress import Progress

    return Progress(total, label, "run", leave=True)
