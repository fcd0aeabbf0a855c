"""Run a checked system and keep its results: ``DIR/results.csv`` (and ``.parquet``), ``DIR/run.json``.

The layout is a contract that scripts and CI jobs rely on:

* ``results.csv`` / ``results.parquet``: a ``time`` column [s] and one column per recorded signal,
  named ``participant.variable``; rows are streamed to disk during the run, so a failed run keeps
  every step up to the failure;
* ``run.json``: metadata (the YAML used, overrides, FMU sha256 and GUID / instantiation token,
  controller configurations, package versions, wall time, algorithm and step order) and, for a
  failed run, ``status: "failed"`` with the error's type, message and context. It is written
  once with ``status: "running"`` before the first step, so even a crashed process leaves one.
"""

from __future__ import annotations

import dataclasses
import datetime
import functools
import json
import math
import platform
import sys
import time as _time
from importlib import metadata as _metadata
from pathlib import Path
from typing import Any

from cosim.documents.outputs import output_folder, refuse_link, replace_text
from cosim.errors import ParticipantExited, ResultsWriteError, RunInterrupted, RunTimeout
from cosim.master import exits
from cosim.master.algorithm import FixedStepAlgorithm
from cosim.master.connections import split_signal
from cosim.master.execution import Execution
from cosim.master.participant import sampled_participants
from cosim.observers import CsvSink, ParquetSink, Recorder
from cosim.observers.recorder import MEMORY_BUDGET
from cosim.runtime.guard import RunGuard
from cosim.runtime.isolate import child_reporter
from cosim.runtime.lock import OutputLock
from cosim.system.build import System

_PACKAGES = ("cosim", "fmpy", "numpy", "scipy", "osqp", "pandas", "pyarrow", "pyyaml", "matplotlib")


def package_versions() -> dict[str, str]:
    """Installed versions of the packages a result depends on (looked up once per process: a
    sweep worker's runs share them)."""
    return dict(_package_versions())


@functools.lru_cache(maxsize=1)
def _package_versions() -> dict[str, str]:
    from cosim import __version__

    versions = {"python": platform.python_version()}
    for name in _PACKAGES:
        try:  # cosim by its own version (a checkout may not be installed; its PyPI name is cosim-fmu)
            versions[name] = __version__ if name == "cosim" else _metadata.version(name)
        except _metadata.PackageNotFoundError:
            versions[name] = "not installed"
    return versions


def _error_record(error: BaseException) -> dict[str, Any]:
    record: dict[str, Any] = {"type": type(error).__name__, "message": str(error)}
    for key in ("participant", "function", "status", "time", "variable", "value"):
        value = getattr(error, key, None)
        if value is not None:
            record[key] = value if isinstance(value, (int, float, str)) else str(value)
    return record


def _jsonable(value: Any) -> Any:
    if dataclasses.is_dataclass(value):
        return {k: _jsonable(v) for k, v in dataclasses.asdict(value).items()}
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, Path):
        return str(value)
    if isinstance(value, (str, int, float, bool)) or value is None:
        return value
    return str(value)


class RunResult:
    """What a run produced: the recorded frame, the metadata written to run.json, the folder.

    ``frame`` (a pandas DataFrame) is built on first access from the recorded rows: a command
    that only writes the results (``cosim run``) never imports pandas."""

    def __init__(self, frame: Any, metadata: dict[str, Any], out_dir: Path | None,
                 error: BaseException | None = None, metrics: dict[str, Any] | None = None,
                 columns: Any = None):
        self._frame = frame  # a DataFrame, or a callable that makes it
        self._columns = columns  # a callable giving column -> numpy array, or None
        self.metadata, self.out_dir, self.error, self.metrics = metadata, out_dir, error, metrics

    def columns(self) -> dict[str, Any] | None:
        """The recorded columns as numpy arrays (each of its type's dtype) without pandas, when
        the rows are in memory; None when they are only in the result files."""
        return self._columns() if self._columns is not None else None

    @property
    def frame(self) -> Any:
        if callable(self._frame):
            self._frame = self._frame()
        return self._frame

    @property
    def ok(self) -> bool:
        return self.error is None

    def __repr__(self) -> str:
        return (f"RunResult(out_dir={self.out_dir!r}, error={self.error!r}, "
                f"steps={self.metadata.get('steps_completed')})")


def _metadata_of(system: System, algorithm: FixedStepAlgorithm, overrides: dict) -> dict[str, Any]:
    spec = system.spec
    controllers = {}
    for name, participant in system.participants.items():
        config = getattr(getattr(participant, "controller", None), "config", None)
        if config is not None:
            controllers[name] = {"controller": participant.registered_name, "config": _jsonable(config)}
            if hasattr(config, "resolved"):  # configs whose None fields take set-dependent defaults
                controllers[name]["resolved"] = _jsonable(config.resolved)
    return {
        "name": spec.name,
        "description": spec.description,
        "run_file": str(spec.file),
        "yaml": spec.text,
        "overrides": _jsonable(overrides),
        "status": "running",
        "time": {"start": spec.time.start, "stop": spec.time.stop, "step": spec.time.step},
        "algorithm": algorithm.ordering,
        "step_order": algorithm.order,
        "loops": _loops_record(system, algorithm),
        "decimation": system.decimation,
        "sampled": sorted(sampled_participants(system)),  # commands in the row they were computed
        "recorded": system.recorded,
        "metrics_kind": (spec.metrics or {}).get("kind"),
        "units": signal_units(system),
        "aliases": dict(system.aliases),
        "notes": list(spec.notes),
        "types": signal_types(system),
        "fmus": {name: {"path": str(info.path), "sha256": info.sha256, "fmi_version": info.fmi_version,
                        "token": info.token, "model_name": info.model_name,
                        "generation_tool": info.generation_tool}
                 for name, info in system.fmus.items()},
        "controllers": controllers,
        "versions": package_versions(),
        "platform": platform.platform(),
        "command": sys.argv,
        "started_at": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
    }


def _loops_record(system: System, algorithm: FixedStepAlgorithm) -> dict[str, Any]:
    """The loop policy and what the analysis decided: delayed connections (with why) and the
    blocks of ``iterate`` (the iteration counts are added when the run ends)."""
    plan = algorithm.loop_plan
    record: dict[str, Any] = {"policy": system.spec.loops.policy}
    if plan is not None:
        record["delayed"] = dict(plan.delayed)
        record["blocks"] = [{"participants": members, "torn": torn} for members, torn in plan.blocks]
    return record


def strict_json(value: Any) -> Any:
    """``value`` with every non-finite float written as the string ``"nan"``, ``"inf"`` or
    ``"-inf"``: JSON has no such numbers and strict parsers reject Python's NaN / Infinity."""
    if isinstance(value, float) and not math.isfinite(value):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")
    if isinstance(value, dict):
        return {k: strict_json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [strict_json(v) for v in value]
    return value


def _write_json(path: Path, data: dict) -> None:
    """Write strict JSON atomically (a temporary file renamed into place); ResultsWriteError
    (and no temporary file left) when the disk refuses, LinkedOutputError for a symbolic link at
    the file or its temporary name (never written through)."""
    replace_text(path, json.dumps(strict_json(data), indent=2, default=str, allow_nan=False) + "\n")


def _with_step_counter(bar, reporter):
    """The progress callback that also stores the completed steps for an isolated run's parent."""
    count = reporter.step_done
    count(0)

    def progress(step: int) -> None:
        count(step)
        bar(step)

    progress.close = bar.close
    return progress


class _Progress:
    """The run's progress (:mod:`cosim.runtime.progress`: a bar on a terminal, a line every few
    seconds in a log), updated about 200 times a run."""

    def __init__(self, total: int, label: str, enabled: bool):
        from cosim.runtime.progress import Progress

        self._progress = Progress(total, label, "step", enabled)
        self._every = max(1, total // 200)

    def __call__(self, step: int) -> None:
        if step % self._every == 0:
            self._progress.update(step)

    def close(self) -> None:
        self._progress.close()


def default_results_folder(spec) -> str:
    """Where ``cosim run`` writes without ``--out``: the run file's ``output.dir``, else
    ``out/<name>``, the run's name as one plain path component (the name may come from an SSP
    archive, which must not choose where results go)."""
    if spec.output_dir:
        return str(spec.output_dir)
    folder = Path(str(spec.name)).name
    if folder in ("", ".", "..") or "\\" in folder:
        from cosim.errors import ConfigError, Problem

        raise ConfigError([Problem("--out", None, "", f"the run's name {spec.name!r} cannot be a results folder "
                                                       f"name; give the folder with --out")])
    return str(Path("out") / folder)


def load_guarded(path, overrides: dict | None, started: float, run_timeout: float | None = None,
                 call_timeout: float | None = None, step: float | None = None, stop: float | None = None,
                 algorithm: str | None = None) -> System:
    """The system of a run file or an .ssp (:func:`cosim.system.load_run_system`), read and built
    under the run guard: the given timeouts from the start, the file's once it is read (the
    given ones win, and are the run's). So a model description of 10^5 variables or an SSP of
    thousands of components cannot outlast ``--timeout`` (counted from ``started``, a
    ``time.monotonic()``); a timeout raises :class:`~cosim.errors.RunTimeout`."""
    from cosim.runtime.guard import preparation_guard
    from cosim.system import build_system, load_run_spec

    with preparation_guard(run_timeout, call_timeout, started, "reading the run and its FMUs") as guard:
        spec = load_run_spec(path, overrides, step=step, stop=stop, algorithm=algorithm)
        limits = dataclasses.replace(spec.limits, run_timeout=run_timeout or spec.limits.run_timeout,
                                     call_timeout=call_timeout or spec.limits.call_timeout)
        guard.set_limits(limits.run_timeout, limits.call_timeout)
        return build_system(dataclasses.replace(spec, limits=limits))


def run_system(system: System, out_dir: Path | str | None = None, formats: tuple[str, ...] = ("csv",),
               overrides: dict | None = None, progress: bool = False, chunk_rows: int = 500,
               hard_stop: bool = True, last_words=None, started: float | None = None) -> RunResult:
    """Run ``system``; write results and run.json into ``out_dir`` if given.

    A run error is not raised: it is returned in :attr:`RunResult.error` and recorded in
    run.json, after the rows recorded up to the failure are on disk. Check ``result.ok``. A
    timeout (``spec.limits``) is such an error (:class:`~cosim.errors.RunTimeout`, status
    ``"timeout"``). An interrupt (SIGINT, SIGTERM, SIGHUP) is recorded (status ``"interrupted"``)
    and raised. When the run is stuck in a call that does not return, the guard
    (:mod:`cosim.runtime.guard`) writes what was recorded and run.json and ends the process
    (``hard_stop=False``: it does not, for callers that must never exit); ``last_words``, if
    given, is called with the :class:`RunResult` so far just before (a suite's worker sends it on).
    ``started``: the ``time.monotonic()`` the run's timeout counts from (the command's start, so
    that loading the FMUs counts too; default: now). Raises OutputBusyError if another process
    writes into ``out_dir``.
    """
    out = Path(out_dir) if out_dir is not None else None
    lock = OutputLock(out).acquire() if out is not None else None
    try:
        return _run(system, out, formats, overrides or {}, progress, chunk_rows, hard_stop, last_words, started)
    finally:
        if lock is not None:
            lock.release()


def _run(system: System, out: Path | None, formats: tuple[str, ...], overrides: dict, progress: bool,
         chunk_rows: int, hard_stop: bool, last_words, started: float | None) -> RunResult:
    spec = system.spec
    algorithm = system.algorithm(_recorded_by_participant(system.recorded, list(system.participants)))
    metadata = _metadata_of(system, algorithm, overrides)
    types = signal_types(system)
    recorder = Recorder(algorithm, system.recorded, [], chunk_rows=chunk_rows, types=types, aliases=system.aliases)
    if out is not None:
        recorder.memory_budget = MEMORY_BUDGET  # flat memory: the files hold every row
    execution = Execution(algorithm, spec.time.start, spec.time.stop, [recorder])  # checks the time grid
    if out is not None:
        recorder.sinks = _open_sinks(out, recorder.columns, types, formats)
        try:
            _write_json(out / "run.json", metadata)
        except BaseException:
            for sink in recorder.sinks:
                sink.close()
            raise
    run = _RunState(system, execution, recorder, metadata, out, child_reporter(), last_words)
    execution.stepping_ended = run.stepping_ended
    limits = spec.limits
    guard = RunGuard(limits.run_timeout, limits.call_timeout, execution.live_progress,
                     run.hard_stop if hard_stop else None, report=run.reporter, started=started, stepping=True)
    bar = _Progress(execution.total_steps, spec.name, progress)
    if run.reporter is not None:
        bar = _with_step_counter(bar, run.reporter)
    wall = _time.perf_counter()
    error: BaseException | None = None
    try:
        with guard, exits.handled_by(run.exited):
            execution.run(bar)
    except Exception as exc:  # any failure of a step is a failed run, recorded with its error
        error = exc
        if isinstance(guard.fired, (RunTimeout, RunInterrupted)):  # it reached the run as an error of the FMU
            guard.acknowledge()  # that caught it: the run timed out or was interrupted, whatever the FMU says
            error = guard.fired
            if isinstance(error, RunInterrupted):
                run.interrupted = True
                raise error from exc
    except RunTimeout as exc:  # the guard's timeout: a failed run with its own status
        guard.acknowledge()
        error = guard.fired if isinstance(guard.fired, RunTimeout) else exc
    except BaseException as exc:  # KeyboardInterrupt, RunInterrupted, SystemExit: record, then let it through
        guard.acknowledge()
        run.interrupted = True
        error = exc
        if isinstance(exc, KeyboardInterrupt) and isinstance(guard.fired, RunInterrupted):
            error = guard.fired  # the same signal, as the guard saw it (with the call in progress)
        raise
    finally:
        bar.close()
        run.finish(error, _time.perf_counter() - wall)
    result = RunResult(_frame_of(recorder, out), metadata, out, error,
                       columns=lambda: None if recorder.spilled else recorder.columns_data())
    if error is None and spec.metrics is not None:
        from cosim.report.metrics import compute_metrics

        if recorder.spilled:
            columns = {c: v.to_numpy() for c, v in result.frame.items()}
        else:
            columns = recorder.columns_data()  # no pandas needed
        result.metrics = compute_metrics(columns, system, spec.metrics)
        if out is not None:
            _write_json(out / "metrics.json", result.metrics)
    return result


def _frame_of(recorder: Recorder, out: Path | None):
    """What makes the run's DataFrame: from the recorder's rows, or, when they outgrew its memory
    budget, from the result files (Parquet when written: it reads back faster)."""
    def frame():
        if not recorder.spilled:
            return recorder.frame()
        from cosim.report.results import read_results

        parquet = out / "results.parquet"
        return read_results(parquet if parquet.is_file() else out)
    return frame


RUN_FILES = ("results.csv", "results.parquet", "results.parquet.tmp", "results.parquet.parts", "run.json",
             "run.json.tmp", "metrics.json", "metrics.json.tmp")  # what a run writes in its folder


def _open_sinks(out: Path, columns: list[str], types: dict[str, str], formats: tuple[str, ...]) -> list:
    output_folder(out)
    for name in RUN_FILES:  # before anything is written: a link planted at any of them is refused
        refuse_link(out / name)
    for stale in ("results.csv", "results.parquet", "metrics.json"):
        (out / stale).unlink(missing_ok=True)
    sinks = []
    try:
        if "csv" in formats:
            sinks.append(CsvSink(out / "results.csv", columns, types))
        if "parquet" in formats:
            sinks.append(ParquetSink(out / "results.parquet", columns, types))
    except BaseException as exc:
        for sink in sinks:
            sink.close()
        if isinstance(exc, OSError):
            raise ResultsWriteError(getattr(exc, "filename", None) or out, exc) from None
        raise
    return sinks


def _rows_on_disk(recorder: Recorder) -> dict[str, Any]:
    """run.json's count of what reached the disk: ``results`` (the files that exist),
    ``rows_recorded`` (the rows every one of them holds) and, when the files differ (a disk that
    filled between two writes of a chunk), ``rows_in_files`` per file. Without files: the rows
    recorded in memory."""
    if not recorder.sinks:
        return {"rows_recorded": recorder.rows, "results": []}
    files = dict(filter(None, (sink.on_disk() for sink in recorder.sinks)))
    record: dict[str, Any] = {"rows_recorded": min(files.values(), default=0), "results": list(files)}
    if len(set(files.values())) > 1 or len(files) < len(recorder.sinks):
        record["rows_in_files"] = files
    return record


def _status(error: BaseException | None, interrupted: bool, terminated: bool) -> str:
    if error is None:
        return "terminated" if terminated else "ok"
    if isinstance(error, RunTimeout):
        return "timeout"
    if isinstance(error, ParticipantExited):
        return "crashed"
    return "interrupted" if interrupted else "failed"


class _RunState:
    """What the end of a run writes, from the run's thread (:meth:`finish`) or, when the run is
    stuck in a call, from the guard's thread just before the process ends (:meth:`hard_stop`)."""

    def __init__(self, system: System, execution: Execution, recorder: Recorder, metadata: dict, out: Path | None,
                 reporter=None, last_words=None):
        self.system, self.execution, self.recorder = system, execution, recorder
        self.last_words = last_words
        self.metadata, self.out = metadata, out
        self.interrupted = False
        self.reporter = reporter  # the progress record of an isolated run's child
        if reporter is not None:
            reporter(out=str(out) if out is not None else None, total=execution.total_steps, finished=False,
                     start=execution.time_of(0), step_size=system.spec.time.step)
            execution.live_counter = reporter.counter_address

    def _update(self, error: BaseException | None, wall: float) -> None:
        execution, termination = self.execution, self.execution.termination
        self.metadata.update(
            status=_status(error, self.interrupted, termination is not None),
            wall_time_s=round(wall, 6),
            initialize_time_s=round(execution.initialize_seconds, 6),
            step_time_s=round(max(execution.run_seconds - execution.initialize_seconds, 0.0), 6),
            steps_completed=execution.step_count,
            steps_total=execution.total_steps,
            **_rows_on_disk(self.recorder),
        )
        self.metadata.pop("phase", None)
        self.metadata["results_complete"] = (
            (execution.step_count == execution.total_steps or termination is not None)
            and self.metadata["rows_recorded"] == execution.step_count + 1)
        if execution.loop_engine:
            self.metadata["loop"] = dict(execution.loop_engine)
        stats = execution.algorithm.loop_iterations
        if stats["steps"]:
            self.metadata["loops"]["iterations"] = {"steps": stats["steps"], "max": stats["max"],
                                                    "mean": round(stats["iterations"] / stats["steps"], 3)}
        if error is not None:
            self.metadata["error"] = _error_record(error)
        if termination is not None:
            self.metadata["termination"] = {"participant": termination.participant, "function": termination.function,
                                            "time": termination.time, "message": str(termination)}

    def stepping_ended(self, error: BaseException | None) -> None:
        """The last row is on disk; the participants are terminated and freed next. run.json says
        so (``phase: "terminate"``, the steps and rows counted): a crash or an exit inside
        terminate or free leaves it complete but for the final status."""
        if self.out is None:
            return
        self._update(error, 0.0)
        self.metadata.update(status="running", phase="terminate", wall_time_s=None)
        _write_json(self.out / "run.json", self.metadata)

    def finish(self, error: BaseException | None, wall: float) -> None:
        self._update(error, wall)
        if self.out is not None:
            _write_json(self.out / "run.json", self.metadata)
        if self.reporter is not None:
            self.reporter(finished=True, step=self.execution.step_count)

    def hard_stop(self, status: str, error: BaseException) -> None:
        """The run is stuck in a call that does not return: keep what was recorded, say why."""
        self.interrupted = status == "interrupted"
        self._keep_and_say(error, "the process was ended by the run guard: a call did not return",
                           f"cosim: {error}: the call did not return, so the process ends here")

    def exited(self, error: ParticipantExited) -> None:
        """A participant called ``exit()`` inside a call (:mod:`cosim.master.exits`, which ends
        the process next): keep what was recorded; run.json ``crashed`` with the call and step."""
        from cosim.runtime.crash import crash_record, position

        done, time = self.execution.live_progress()
        phase = self.metadata.get("phase") or (None if self.execution.initialized else "initialize")
        where, time = position(done, self.execution.total_steps, time, phase)
        error = ParticipantExited(error.participant, error.function, error.exit_function, error.exit_status, time)
        self.metadata["crash"] = crash_record(error.participant, error.function, done, error.time,
                                              exit_function=error.exit_function, exit_status=error.exit_status)
        ended = "while the participants were terminated" if phase == "terminate" else "before the run ended"
        self._keep_and_say(error, f"the process was ended by {error.exit_function}() inside an FMU",
                           f"cosim: {_without_time(error)}{where}, {ended}: the process ends here with exit code "
                           f"{exits.EXIT_CODE}")

    def _keep_and_say(self, error: BaseException, stopped: str, line: str) -> None:
        """The process ends next: the rows recorded so far to disk, run.json with the error and
        ``stopped``, the results handed on (a suite's worker), then ``line`` (with where the
        results are) on stderr."""
        started = self.metadata.get("started_at")
        try:
            self.execution.salvage()  # the rows the compiled loop recorded since Python last entered it
        except Exception:  # noqa: BLE001 - the process ends next; keep what can be kept
            pass
        try:
            self.recorder.simulation_ended(error)  # the partial chunk, and every sink closed
        except Exception:  # noqa: BLE001 - the process ends next; keep what can be kept
            pass
        phase = self.metadata.get("phase")
        self._update(error, 0.0)
        if phase:
            self.metadata["phase"] = phase
        self.metadata["wall_time_s"] = None
        self.metadata["stopped"] = stopped
        self.metadata.setdefault("started_at", started)
        for participant in self.system.participants.values():
            discard = getattr(participant, "discard_files", None)
            if discard is not None:
                discard()
        where = f"; results so far in {self.out}" if self.out is not None else ""
        try:
            if self.out is not None:
                _write_json(self.out / "run.json", self.metadata)
        except ResultsWriteError as exc:
            where += f" (run.json not written: {exc})"
        if self.reporter is not None:
            self.reporter(finished=True)
        if self.last_words is not None:
            try:
                self.last_words(RunResult(_frame_of(self.recorder, self.out)(), self.metadata, self.out, error))
            except Exception as exc:  # noqa: BLE001 - the process ends next
                where += f" (the results could not be handed on: {exc})"
        print(f"{line}{where}", file=sys.stderr, flush=True)


def _without_time(error: ParticipantExited) -> str:
    """The exit's message without its time (the line that prints it names the step and time)."""
    return str(ParticipantExited(error.participant, error.function, error.exit_function, error.exit_status))


def _variable_of(system: System, signal: str):
    participant, variable = split_signal(system.aliases.get(signal, signal), list(system.participants))
    return system.participants[participant].outputs[variable]


def signal_types(system: System) -> dict[str, str]:
    """The FMI type of every recorded column (``Float64`` for controllers and sources)."""
    return {signal: _variable_of(system, signal).fmi_type for signal in [*system.recorded, *system.aliases]}


def signal_units(system: System) -> dict[str, str]:
    """The unit of every recorded column ("" when it has none)."""
    return {signal: _variable_of(system, signal).unit for signal in [*system.recorded, *system.aliases]}


def _recorded_by_participant(signals: list[str], names: list[str]) -> dict[str, list[str]]:
    result: dict[str, list[str]] = {}
    for signal in signals:
        participant, variable = split_signal(signal, names)
        result.setdefault(participant, []).append(variable)
    return result
