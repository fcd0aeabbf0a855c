"""Executing suite runs: in local worker processes (default) or on a Dask cluster.

Runs are independent. :func:`execute_task` runs one :class:`~cosim.validate.suite.RunTask` in
the current process and returns a picklable :class:`RunOutcome` holding the recorded results
(Parquet bytes) and the run's metadata; the caller writes files and evaluates criteria, so
workers need neither write access to the output folder nor the criteria.

Isolation. A run whose FMU crashes the process (abort, segfault) must not take the suite with
it. Locally, runs go to a :class:`concurrent.futures.ProcessPoolExecutor` with at most one run
in flight per worker; when a worker dies the pool breaks, and every run that was in flight is
re-run alone in a fresh single-worker pool, so exactly the crashing run gets a ``crashed``
outcome and the others complete normally. On Dask (``dask.distributed``) a worker that dies is
restarted by its nanny and the scheduler marks the task as failed (``KilledWorker``); the
LocalCluster created by ``--dask local`` is configured with ``allowed-failures: 0`` so that a
crashing run is not retried on other workers.

Workers keep loaded FMUs between runs (:mod:`cosim.participants.fmu_pool`): a run of an FMU already loaded
in that worker resets the instance instead of unpacking and instantiating it again
(``COSIM_FMU_REUSE=0`` in the workers' environment turns that off).
"""

from __future__ import annotations

import io
import logging
import multiprocessing
import os
from collections import deque
from collections.abc import Callable, Iterable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from typing import Any

from cosim.validate.suite import RunTask


@dataclass(frozen=True)
class RunOutcome:
    """What a run produced: ``status`` is ``ok``, ``failed`` (an error the run reported) or
    ``crashed`` (the worker process died)."""

    digest: str
    label: str
    status: str
    error: dict[str, Any] | None = None
    metadata: dict[str, Any] = field(default_factory=dict)
    results: bytes | None = None  # Parquet
    worker: str = ""

    def frame(self):
        import pandas as pd

        return pd.read_parquet(io.BytesIO(self.results)) if self.results else None


def _frame_bytes(frame) -> bytes:
    buffer = io.BytesIO()
    frame.to_parquet(buffer, index=False)
    return buffer.getvalue()


def execute_task(task: RunTask) -> RunOutcome:
    """Run one task in this process (with FMU reuse) and return its outcome."""
    from cosim.participants import fmu_pool
    from cosim.runner import run_system
    from cosim.system import build_system
    from cosim.validate.suite import apply_variant, parsed_run

    fmu_pool.enable(os.environ.get("COSIM_FMU_REUSE", "1") != "0")
    worker = f"{os.uname().nodename}:{os.getpid()}"
    try:
        system = build_system(apply_variant(parsed_run(task.run_text, task.run_file), task))
        result = run_system(system, None, overrides=task.overrides)
    except Exception as exc:  # noqa: BLE001 - any error of one run is that run's verdict, not the suite's
        return RunOutcome(task.digest, task.label, "failed", {"type": type(exc).__name__, "message": str(exc)},
                          worker=worker)
    metadata = dict(result.metadata)
    metadata.pop("yaml", None)
    metadata["fmu_pool"] = fmu_pool.statistics()
    status = "ok" if result.ok else "failed"
    return RunOutcome(task.digest, task.label, status, metadata.get("error"), metadata,
                      _frame_bytes(result.frame), worker)


def _crashed(task: RunTask, detail: str) -> RunOutcome:
    return RunOutcome(task.digest, task.label, "crashed",
                      {"type": "WorkerCrashed", "message": f"the worker process died during the run ({detail})"})


def _pool(workers: int) -> ProcessPoolExecutor:
    # spawn: a clean interpreter per worker, as on a Dask cluster (no inherited FMU state).
    return ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"))


def _run_alone(task: RunTask) -> RunOutcome:
    with _pool(1) as executor:
        try:
            return executor.submit(execute_task, task).result()
        except BrokenProcessPool as exc:
            return _crashed(task, str(exc) or "BrokenProcessPool")


def run_local(tasks: Iterable[RunTask], workers: int, on_outcome: Callable[[RunOutcome], None]) -> None:
    """Run tasks on ``workers`` local processes; a crash affects only its own run."""
    pending = deque(tasks)
    executor = _pool(workers)
    in_flight: dict[Any, RunTask] = {}
    try:
        while pending or in_flight:
            while pending and len(in_flight) < workers:
                task = pending.popleft()
                in_flight[executor.submit(execute_task, task)] = task
            done, _ = wait(list(in_flight), return_when=FIRST_COMPLETED)
            suspects = []
            for future in done:
                task = in_flight.pop(future)
                try:
                    on_outcome(future.result())
                except BrokenProcessPool:
                    suspects.append(task)
            if suspects:
                # The pool is broken: every run still in flight is a suspect too.
                suspects.extend(in_flight.values())
                in_flight.clear()
                executor.shutdown(wait=True, cancel_futures=True)
                for task in suspects:
                    on_outcome(_run_alone(task))
                executor = _pool(workers)
    finally:
        executor.shutdown(wait=True, cancel_futures=True)


def run_in_process(tasks: Iterable[RunTask], on_outcome: Callable[[RunOutcome], None]) -> None:
    """Run tasks one by one in this process (``--workers 0``: no isolation, for debugging)."""
    from cosim.participants import fmu_pool

    was_enabled = fmu_pool.enabled()
    try:
        for task in tasks:
            on_outcome(execute_task(task))
    finally:
        fmu_pool.enable(was_enabled)  # frees the pooled instances unless the caller had the pool on


def _quiet_dask_logging() -> None:
    """distributed logs every scheduler event at INFO; keep that for --verbose only."""
    if logging.getLogger().getEffectiveLevel() <= logging.DEBUG:
        return
    for name in list(logging.root.manager.loggerDict):
        if name == "distributed" or name.startswith("distributed."):
            logging.getLogger(name).setLevel(logging.WARNING)


def run_dask(tasks: Iterable[RunTask], address: str, workers: int,
             on_outcome: Callable[[RunOutcome], None]) -> None:
    """Run tasks on a Dask cluster at ``address``, or on a new LocalCluster for ``"local"``."""
    import dask
    from dask.distributed import Client, LocalCluster, as_completed

    _quiet_dask_logging()
    tasks = list(tasks)
    cluster = None
    if address == "local":
        with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
            cluster = LocalCluster(n_workers=max(1, workers), threads_per_worker=1, processes=True,
                                   dashboard_address=":0", silence_logs=logging.WARNING)
        client = Client(cluster)
    else:
        client = Client(address)
    try:
        futures = {client.submit(execute_task, task, pure=False, key=f"cosim-run-{task.label}-{task.digest}"): task
                   for task in tasks}
        for future in as_completed(futures):
            task = futures[future]
            try:
                on_outcome(future.result())
            except Exception as exc:  # KilledWorker and friends: the worker died with the run
                on_outcome(_crashed(task, f"{type(exc).__name__}: {exc}"))
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
