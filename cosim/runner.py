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
import json
import math
import platform
import sys
import time as _time
from dataclasses import dataclass
from importlib import metadata as _metadata
from pathlib import Path
from typing import Any

from cosim.master.algorithm import FixedStepAlgorithm
from cosim.master.execution import Execution
from cosim.observers import CsvSink, ParquetSink, Recorder
from cosim.system.build import System

_PACKAGES = ("cosim", "fmpy", "numpy", "scipy", "osqp", "pandas", "pyarrow", "pyyaml", "matplotlib")


def package_versions() -> dict[str, str]:
    """Installed versions of the packages a result depends on."""
    versions = {"python": platform.python_version()}
    for name in _PACKAGES:
        try:
            versions[name] = _metadata.version(name)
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


@dataclass
class RunResult:
    """What a run produced: the recorded frame, the metadata written to run.json, the folder."""

    frame: Any  # pandas.DataFrame
    metadata: dict[str, Any]
    out_dir: Path | None
    error: BaseException | None = None
    metrics: dict[str, Any] | None = None

    @property
    def ok(self) -> bool:
        return self.error is None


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
        "decimation": system.decimation,
        "recorded": system.recorded,
        "metrics_kind": (spec.metrics or {}).get("kind"),
        "units": {signal: system.participants[signal.partition(".")[0]].outputs[signal.partition(".")[2]].unit
                  for signal in system.recorded},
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
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(strict_json(data), indent=2, default=str, allow_nan=False) + "\n")
    tmp.replace(path)


class _Progress:
    """A tqdm bar that appears only when a run takes longer than a second (and on a terminal)."""

    def __init__(self, total: int, label: str, enabled: bool):
        self._bar = None
        if enabled:
            from tqdm import tqdm

            self._bar = tqdm(total=total, desc=label, unit="step", delay=1.0, leave=False,
                             mininterval=0.25, file=sys.stderr)
        self._every = max(1, total // 200)

    def __call__(self, step: int) -> None:
        if self._bar is not None and step % self._every == 0:
            self._bar.update(step - self._bar.n)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()


def run_system(system: System, out_dir: Path | str | None = None, formats: tuple[str, ...] = ("csv",),
               overrides: dict | None = None, progress: bool = False, chunk_rows: int = 500) -> RunResult:
    """Run ``system``; write results and run.json into ``out_dir`` if given.

    A run error is not raised: it is returned in :attr:`RunResult.error` and recorded in
    run.json, after the rows recorded up to the failure are on disk. Check ``result.ok``.
    """
    spec = system.spec
    algorithm = FixedStepAlgorithm(system.participants, system.connections, spec.time.step,
                                   system.decimation, _recorded_by_participant(system.recorded),
                                   spec.algorithm, spec.on_nan)
    out = Path(out_dir) if out_dir is not None else None
    sinks = []
    metadata = _metadata_of(system, algorithm, overrides or {})
    columns = ["time", *system.recorded]
    types = signal_types(system)
    recorder = Recorder(algorithm, system.recorded, sinks, chunk_rows=chunk_rows, types=types)
    execution = Execution(algorithm, spec.time.start, spec.time.stop, [recorder])  # checks the time grid
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        for stale in ("results.csv", "results.parquet", "metrics.json"):
            (out / stale).unlink(missing_ok=True)
        if "csv" in formats:
            sinks.append(CsvSink(out / "results.csv", columns, types))
        if "parquet" in formats:
            sinks.append(ParquetSink(out / "results.parquet", columns, types))
        _write_json(out / "run.json", metadata)
    recorder.sinks = sinks
    bar = _Progress(execution.total_steps, spec.name, progress)
    wall = _time.perf_counter()
    error: BaseException | None = None
    interrupted = False
    try:
        execution.run(bar)
    except Exception as exc:  # any failure of a step is a failed run, recorded with its error
        error = exc
    except BaseException as exc:  # KeyboardInterrupt, SystemExit: record, then let it through
        error, interrupted = exc, True
        raise
    finally:
        bar.close()
        termination = execution.termination
        metadata.update(
            status=("terminated" if termination is not None else "ok") if error is None
            else ("interrupted" if interrupted else "failed"),
            wall_time_s=round(_time.perf_counter() - wall, 6),
            initialize_time_s=round(execution.initialize_seconds, 6),
            step_time_s=round(max(execution.run_seconds - execution.initialize_seconds, 0.0), 6),
            steps_completed=execution.step_count,
            steps_total=execution.total_steps,
            rows_recorded=recorder.rows,
            results=[sink.path.name for sink in sinks],
        )
        if error is not None:
            metadata["error"] = _error_record(error)
        if termination is not None:
            metadata["termination"] = {"participant": termination.participant, "function": termination.function,
                                       "time": termination.time, "message": str(termination)}
        if out is not None:
            _write_json(out / "run.json", metadata)
    frame = recorder.frame()
    metrics = None
    if error is None and spec.metrics is not None:
        from cosim.report.metrics import compute_metrics

        metrics = compute_metrics(frame, system, spec.metrics)
        if out is not None:
            _write_json(out / "metrics.json", metrics)
    return RunResult(frame, metadata, out, error, metrics)


def signal_types(system: System) -> dict[str, str]:
    """The FMI type of every recorded signal (``Float64`` for controllers and sources)."""
    types = {}
    for signal in system.recorded:
        participant, _, variable = signal.partition(".")
        types[signal] = system.participants[participant].outputs[variable].fmi_type
    return types


def _recorded_by_participant(signals: list[str]) -> dict[str, list[str]]:
    result: dict[str, list[str]] = {}
    for signal in signals:
        participant, _, variable = signal.partition(".")
        result.setdefault(participant, []).append(variable)
    return result
