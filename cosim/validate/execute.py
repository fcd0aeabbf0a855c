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

Pool size. A suite never starts more workers than it has runs, nor more than
:data:`WORKERS_PER_CPU` per CPU this process may use (:func:`pool_size`); a request above
:data:`MAX_WORKERS` is refused (``cosim validate --workers``: a usage error). The same holds for
the workers of ``--dask local``.

Workers keep loaded FMUs between runs (:mod:`cosim.participants.fmu_pool`): a run of an FMU already loaded
in that worker resets the instance instead of unpacking and instantiating it again
(``COSIM_FMU_REUSE=0`` in the workers' environment turns that off).
"""

from __future__ import annotations

import io
import logging
import multiprocessing
import os
import pickle
import time
from collections.abc import Callable, Iterable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cosim.documents import scratch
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
    results_at: str | None = None  # a URL (fsspec) holding the Parquet results instead of ``results``

    def frame(self):
        import pandas as pd

        if self.results is None and self.results_at is not None:
            import fsspec

            with fsspec.open(self.results_at, "rb") as stream:
                return pd.read_parquet(io.BytesIO(stream.read()))
        return pd.read_parquet(io.BytesIO(self.results)) if self.results else None


def _frame_bytes(frame) -> bytes:
    buffer = io.BytesIO()
    frame.to_parquet(buffer, index=False)
    return buffer.getvalue()


def _result_bytes(result) -> bytes:
    """The run's results as Parquet bytes: from the recorder's columns through pyarrow (no
    DataFrame in between), as pandas would write the frame."""
    columns = result.columns()
    if columns is None:
        return _frame_bytes(result.frame)
    import pyarrow as pa
    import pyarrow.parquet as pq

    buffer = io.BytesIO()
    pq.write_table(pa.table(columns), buffer)
    return buffer.getvalue()


def execute_task(task: RunTask, relocate: dict[str, str] | None = None, results_url: str | None = None) -> RunOutcome:
    """Run one task in this process (with FMU reuse) and return its outcome.

    ``relocate`` maps the client's paths of the run's files to local copies (a worker without
    the client's file system, :mod:`cosim.validate.transfer`); with ``results_url`` the results
    go there (fsspec) instead of into the outcome.

    If the run's guard must end the process (a call that does not return past the timeout), the
    outcome so far (status ``timeout``, the rows recorded) is written to this worker's mailbox
    first, where the suite's process finds it (:func:`run_local`).
    """
    from cosim.errors import RunTimeout
    from cosim.participants import fmu_pool
    from cosim.runner import run_system
    from cosim.runtime.guard import preparation_guard
    from cosim.system import build_system
    from cosim.validate.suite import apply_variant, parsed_run

    fmu_pool.enable(os.environ.get("COSIM_FMU_REUSE", "1") != "0")
    worker = f"{os.uname().nodename}:{os.getpid()}"
    started = time.monotonic()  # the run's timeout counts loading its FMUs too
    try:
        spec = apply_variant(parsed_run(task.run_text, task.run_file), task)
        if relocate:
            from cosim.validate.transfer import relocated

            spec = relocated(spec, relocate)
        with preparation_guard(task.limits.run_timeout, task.limits.call_timeout, started, "loading the run's FMUs"):
            system = build_system(spec)
        result = run_system(system, None, overrides=task.overrides, started=started,
                            last_words=lambda r: _leave_last_words(task, _outcome(task, r, worker)))
    except RunTimeout as exc:
        return RunOutcome(task.digest, task.label, "timeout", {"type": "RunTimeout", "message": str(exc)}, worker=worker)
    except Exception as exc:  # noqa: BLE001 - any error of one run is that run's verdict, not the suite's
        return RunOutcome(task.digest, task.label, "failed", {"type": type(exc).__name__, "message": str(exc)},
                          worker=worker)
    return _outcome(task, result, worker, results_url)


def execute_remote(task: RunTask, files: dict[str, tuple[str, bytes]], results_url: str | None = None) -> RunOutcome:
    """Run ``task`` on a Dask worker from the ``files`` that travelled to it (client path ->
    (sha256, bytes); :mod:`cosim.validate.transfer`)."""
    from cosim.validate.transfer import materialise

    return execute_task(task, relocate=materialise(files), results_url=results_url)


def _outcome(task: RunTask, result, worker: str, results_url: str | None = None) -> RunOutcome:
    from cosim.participants import fmu_pool

    metadata = dict(result.metadata)
    metadata.pop("yaml", None)
    metadata["fmu_pool"] = fmu_pool.statistics()
    status = {"ok": "ok", "terminated": "ok", "timeout": "timeout"}.get(metadata.get("status"), "failed")
    data = _result_bytes(result)
    where = None
    if results_url is not None:
        import fsspec

        where = f"{results_url.rstrip('/')}/{task.digest}-{_label_hash(task.label)}.parquet"
        with fsspec.open(where, "wb", auto_mkdir=True) as stream:
            stream.write(data)
        data = None
    return RunOutcome(task.digest, task.label, status, metadata.get("error"), metadata, data, worker, where)


def _label_hash(label: str) -> str:
    import hashlib

    return hashlib.sha256(label.encode()).hexdigest()[:12]


# -- local worker processes ------------------------------------------------------------------

MAX_WORKERS = 1024  # a request for more worker processes is refused
WORKERS_PER_CPU = 4  # the pool never exceeds this many processes per CPU


def usable_cpus() -> int:
    """The CPUs this process may run on (its affinity where the platform tells it)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def pool_size(requested: int, runs: int) -> int:
    """How many worker processes a suite of ``runs`` runs starts when ``requested`` are asked
    for: never more than the runs, nor :data:`WORKERS_PER_CPU` per usable CPU (a warning says so
    when that cap cuts the request); 0 stays 0 (the runs go in this process). ValueError for a
    request that is not a whole number in ``[0, MAX_WORKERS]``."""
    if isinstance(requested, bool) or not isinstance(requested, int) or not 0 <= requested <= MAX_WORKERS:
        raise ValueError(f"workers must be a whole number from 0 to {MAX_WORKERS}, got {requested!r}")
    cap = WORKERS_PER_CPU * usable_cpus()
    if min(requested, runs) > cap:
        logging.getLogger(__name__).warning("%d workers asked for; starting %d (at most %d per CPU, %d CPUs)",
                                            requested, cap, WORKERS_PER_CPU, usable_cpus())
    return min(requested, max(runs, 1), cap)

MAILBOX_ENV = "COSIM_WORKER_MAILBOX"


def _mailbox_file(mailbox: Path, task: RunTask) -> Path:

    return mailbox / f"{task.digest}-{_label_hash(task.label)}.outcome"


def _leave_last_words(task: RunTask, outcome: RunOutcome) -> None:
    mailbox = os.environ.get(MAILBOX_ENV)
    if mailbox:
        target = _mailbox_file(Path(mailbox), task)
        tmp = target.with_suffix(".tmp")
        tmp.write_bytes(pickle.dumps(outcome))
        tmp.replace(target)


def _worker_started(mailbox: str, warm: tuple[str, ...] = (), suite_pid: int | None = None) -> None:
    """Initializer of every local worker: die with the suite's process (``suite_pid``, given by
    the suite: a worker that starts after the suite died must not take its new parent for it),
    say who we are, and pay the imports the runs need now (``warm``: module names), before the
    first run arrives."""
    os.environ[MAILBOX_ENV] = mailbox
    die_with_parent(suite_pid)
    (Path(mailbox) / f"worker-{os.getpid()}").touch()
    _warm_imports(warm)


WARM_MODULES = ("cosim.runner", "cosim.system", "cosim.validate.suite", "cosim.participants.fmu", "fmpy.fmi2",
                "fmpy.fmi3", "pyarrow.parquet", "pandas")  # pyarrow imports pandas when it converts arrays


def warm_modules(tasks: Iterable[RunTask]) -> tuple[str, ...]:
    """What a worker imports before its first run: cosim's run path, pyarrow and pandas (the
    outcome's Parquet), and the built-in controllers the tasks' run files name."""
    import re

    from controllers.registry import BUILTIN

    named = set()
    for task in tasks:
        named.update(re.findall(r"controller:\s*[\"']?([A-Za-z_][\w]*)", task.run_text))
    return WARM_MODULES + tuple(b.module for b in BUILTIN if b.name in named)


def _warm_up() -> int:
    return os.getpid()


def _warm_imports(modules: tuple[str, ...]) -> None:
    """Import what the runs need, once, before the first (a worker's start)."""
    import importlib

    for module in modules:
        try:
            importlib.import_module(module)
        except ImportError:  # the run that needs it reports it
            pass


def _warm_imports_plugin(modules: tuple[str, ...]):
    """A Dask worker plugin that makes the imports of :func:`_warm_imports` when a worker starts
    (distributed is imported here, not with this module: a local suite does not pay for it)."""
    from distributed.diagnostics.plugin import WorkerPlugin

    class WarmImports(WorkerPlugin):
        def __init__(self, names: tuple[str, ...]):
            self.names = tuple(names)

        def setup(self, worker) -> None:
            _warm_imports(self.names)

    return WarmImports(modules)


class LocalWorkers:
    """Local worker processes started before the suite needs them (``warm``: the modules they
    import at start), so that starting them overlaps the suite's checking; reused by
    :func:`run_local`, which replaces the pool when a crash breaks it."""

    def __init__(self, workers: int, warm: tuple[str, ...] = ()):
        self.workers, self.warm = workers, warm
        self.mailbox = scratch.temporary_folder("cosim-workers-")
        self.executor = self.new_pool()
        for _ in range(workers):  # one submission per worker starts every process now
            self.executor.submit(_warm_up)

    def new_pool(self) -> ProcessPoolExecutor:
        # spawn: a clean interpreter per worker, as on a Dask cluster (no inherited FMU state).
        return ProcessPoolExecutor(max_workers=self.workers, mp_context=multiprocessing.get_context("spawn"),
                                   initializer=_worker_started, initargs=(str(self.mailbox), self.warm, os.getpid()))

    def close(self, kill: bool = False) -> None:
        if kill:
            _kill_workers(self.mailbox)
        self.executor.shutdown(wait=True, cancel_futures=True)
        scratch.remove(self.mailbox)
        scratch.sweep_stale()  # the FMU folders of workers that were killed or crashed (their pids are gone)

    def __enter__(self) -> LocalWorkers:
        return self

    def __exit__(self, *exc) -> None:
        self.close(kill=exc[0] is not None)


def die_with_parent(parent: int | None = None) -> None:
    """Make this process end when its parent (``parent``: its pid as the parent knows it; default
    the current parent) does, however the parent ends (kill -9 included): Linux'
    PR_SET_PDEATHSIG, and elsewhere a thread that watches the parent's pid. A parent that is
    already gone ends this process at once."""
    import signal
    import sys
    import threading

    parent = os.getppid() if parent is None else parent
    if os.getppid() != parent:  # the parent died while this process was starting
        os._exit(1)
    if sys.platform.startswith("linux"):
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        if libc.prctl(1, signal.SIGKILL, 0, 0, 0) == 0:  # PR_SET_PDEATHSIG
            if os.getppid() != parent:  # the parent died before the call
                os._exit(1)
            return

    def watch() -> None:
        import time

        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, name="cosim-parent-watch", daemon=True).start()


def _crashed(task: RunTask, detail: str) -> RunOutcome:
    return RunOutcome(task.digest, task.label, "crashed",
                      {"type": "WorkerCrashed", "message": f"the worker process died during the run ({detail})"})


def _alone_entry(task: RunTask, mailbox: str, connection, suite_pid: int | None = None) -> None:
    _worker_started(mailbox, suite_pid=suite_pid)
    connection.send(execute_task(task))
    connection.close()


def _run_alone(task: RunTask, mailbox: Path, deadline: float | None) -> RunOutcome:
    """Run one task in a process of its own, to learn how it ends: its outcome, its last words
    (a timeout), or how the process died (the signal or exit code)."""
    context = multiprocessing.get_context("spawn")
    receiver, sender = context.Pipe(duplex=False)
    process = context.Process(target=_alone_entry, args=(task, str(mailbox), sender, os.getpid()), daemon=True)
    process.start()
    sender.close()
    outcome, killed = None, False
    try:
        if receiver.poll(deadline):
            outcome = receiver.recv()
    except (EOFError, OSError):
        pass
    if outcome is None and process.is_alive():  # past the deadline: the guard could not end it
        process.join(1.0)
        if process.is_alive():
            process.kill()
            killed = True
    process.join()
    receiver.close()
    if outcome is not None:
        return outcome
    words = _mailbox_file(mailbox, task)
    if words.exists():
        return pickle.loads(words.read_bytes())
    if killed:
        return _timed_out(task, task.limits.run_timeout)
    return _crashed(task, exit_description(process.exitcode))


def exit_description(exitcode: int | None) -> str:
    """``killed by SIGSEGV (segmentation fault)`` or ``exit code 3``."""
    import signal

    if exitcode is None:
        return "still running"
    if exitcode < 0:
        name = signal.Signals(-exitcode).name
        return f"killed by {name} ({(signal.strsignal(-exitcode) or name).lower()})"
    return f"exit code {exitcode}"


def _timed_out(task: RunTask, seconds: float | None) -> RunOutcome:
    return RunOutcome(task.digest, task.label, "timeout",
                      {"type": "RunTimeout", "message": f"timeout: the run took longer than {seconds:g} s and its "
                                                        f"worker was killed (the run guard inside could not end it)"})


def _deadline(task: RunTask) -> float | None:
    """How long the suite's process waits for a run before it kills the worker: the run's timeout
    and a margin for the worker's own guard (which ends the run with its rows kept) to act first."""
    seconds = task.limits.run_timeout
    return None if seconds is None else seconds + 30.0


def _worker_pids(mailbox: Path) -> list[int]:
    return [int(p.name.split("-", 1)[1]) for p in mailbox.glob("worker-*")]


def _kill_workers(mailbox: Path) -> None:
    import signal

    for pid in _worker_pids(mailbox):
        try:
            os.kill(pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass


def run_local(tasks: Iterable[RunTask], workers: int, on_outcome: Callable[[RunOutcome], None],
              pool: LocalWorkers | None = None) -> None:
    """Run tasks on ``workers`` local processes (those of ``pool`` if given, else started here);
    a crash or a hang affects only its own run.

    A worker whose run ends the process (a crash, or a hang the run guard ends) breaks the pool:
    the runs in flight are taken from the mailbox where that run left its last words, or re-run
    alone in a process of their own to learn how they end. A run past its deadline
    (:func:`_deadline`) has its worker killed. However this process ends, its workers end too.
    """
    if pool is None:
        tasks = list(tasks)
        with LocalWorkers(workers, warm_modules(tasks)) as own:
            return run_local(tasks, workers, on_outcome, own)
    fresh = iter(tasks)  # consumed as workers free up: a checked generator may still be checking

    def next_task() -> RunTask | None:
        return next(fresh, None)

    waiting = next_task()
    workers = pool.workers
    mailbox = pool.mailbox
    executor = pool.executor
    in_flight: dict[Any, tuple[RunTask, float | None]] = {}
    try:
        while waiting is not None or in_flight:
            broken = False
            while waiting is not None and len(in_flight) < workers:
                deadline = _deadline(waiting)
                try:
                    future = executor.submit(execute_task, waiting)
                except BrokenProcessPool:  # a worker died since the last look: recover below
                    broken = True
                    break
                in_flight[future] = (waiting, None if deadline is None else time.monotonic() + deadline)
                waiting = next_task()
            timeouts = [d - time.monotonic() for _, d in in_flight.values() if d is not None]
            done, _ = wait(list(in_flight), timeout=0.0 if broken else max(0.0, min(timeouts)) if timeouts else None,
                           return_when=FIRST_COMPLETED)
            if broken and not done:  # every run in flight died with the pool: find out how
                done = set(in_flight)
                wait(done)
            suspects, late = [], []
            for future in done:
                task, _ = in_flight.pop(future)
                try:
                    on_outcome(future.result())
                except BrokenProcessPool:
                    suspects.append(task)
            now = time.monotonic()
            late = [f for f, (_, d) in in_flight.items() if d is not None and now >= d]
            if late:
                _kill_workers(mailbox)
                for future in late:
                    task, _ = in_flight.pop(future)
                    on_outcome(_timed_out(task, task.limits.run_timeout))
            if suspects or late or broken:
                # The pool is broken: every run still in flight is a suspect too.
                suspects.extend(t for t, _ in in_flight.values())
                in_flight.clear()
                _kill_workers(mailbox)
                executor.shutdown(wait=True, cancel_futures=True)
                for task in suspects:
                    words = _mailbox_file(mailbox, task)
                    if words.exists():
                        on_outcome(pickle.loads(words.read_bytes()))
                    else:
                        on_outcome(_run_alone(task, mailbox, _deadline(task)))
                for stale in mailbox.glob("worker-*"):
                    stale.unlink()
                executor = pool.executor = pool.new_pool()
    finally:
        if in_flight or waiting is not None:  # interrupted: do not wait for runs nobody will read
            _kill_workers(mailbox)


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


def _connect(client_class, address: str):
    """A Client of the scheduler at ``address``; ClusterError naming it when it cannot be reached."""
    from cosim.errors import ClusterError

    try:
        return client_class(address, timeout="10s")
    except (OSError, TimeoutError, ValueError, TypeError) as exc:
        raise ClusterError(f"cannot reach the Dask scheduler at {address!r} (waited 10 s): "
                           f"{str(exc).splitlines()[0] if str(exc) else type(exc).__name__}") from None


class DaskCluster:
    """The Dask client of a suite: a new LocalCluster (``"local"``) whose workers start in the
    background while the suite is checked, or the scheduler at an address."""

    def __init__(self, address: str, workers: int, warm: tuple[str, ...] = ()):
        import dask
        from dask.distributed import Client, LocalCluster

        _quiet_dask_logging()
        self.cluster = None
        self.expected = 0
        if address == "local":
            with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
                self.cluster = LocalCluster(n_workers=0, threads_per_worker=1, processes=True,
                                            dashboard_address=":0", silence_logs=logging.WARNING)
            self.client = Client(self.cluster)
            self.expected = max(1, workers)
        else:
            self.client = _connect(Client, address)
        if warm:  # every worker, present or joining, imports what the runs need when it starts
            self.client.register_plugin(_warm_imports_plugin(warm), name="cosim-warm-imports")
        if self.cluster is not None:
            self.cluster.scale(self.expected)  # the workers start while the suite is checked

    def ready(self) -> None:
        if self.expected:
            self.client.wait_for_workers(self.expected, timeout=120)

    def close(self) -> None:
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()


def run_dask(tasks: Iterable[RunTask], address: str | DaskCluster, workers: int,
             on_outcome: Callable[[RunOutcome], None], results_url: str | None = None) -> None:
    """Run tasks on a Dask cluster at ``address`` (or a :class:`DaskCluster`), or on a new
    LocalCluster for ``"local"``.

    The workers need not see the client's files: the run's FMUs, archives and CSV files travel
    to them by content hash (:mod:`cosim.validate.transfer`); each worker imports what the runs
    need once, before the first. Results come back, or go to ``results_url`` (fsspec)."""
    from dask.distributed import as_completed

    from cosim.validate.transfer import scatter_files

    tasks = list(tasks)
    cluster = address if isinstance(address, DaskCluster) else DaskCluster(address, workers, warm_modules(tasks))
    client = cluster.client
    try:
        cluster.ready()
        files = scatter_files(client, tasks)
        futures = {client.submit(execute_remote, task, files[task.label], results_url, pure=False,
                                 key=f"cosim-run-{task.label}-{task.digest}"): task
                   for task in tasks}
        for future in as_completed(futures):
            task = futures[future]
            try:
                on_outcome(future.result())
            except Exception as exc:  # KilledWorker and friends: the worker died with the run
                on_outcome(_crashed(task, f"{type(exc).__name__}: {exc}"))
    finally:
        if cluster is not address:
            cluster.close()
