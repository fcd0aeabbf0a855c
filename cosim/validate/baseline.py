"""Regression baselines of a suite: each run's results as they were, and a comparison against them.

``cosim validate SUITE --save-baseline DIR`` writes, for every run that completed,
``DIR/runs/<slug>.parquet`` with ``time`` and the baseline's signals (those the criteria name and
those the suite's ``baseline: {signals: [...]}`` adds) and ``DIR/baseline.json``: the suite, the
tolerances, the package versions and, per run label, its file, its input hash, the FMUs' sha256
and the versions that made it. ``cosim validate SUITE --baseline DIR`` adds a ``baseline``
verdict to every run: each baseline signal inside the band of :mod:`cosim.validate.band` around
its baseline (tolerances from the suite's ``baseline:``, default ``rel 1e-3, abs 1e-6, time 0``),
and the run as long as its baseline. Runs are matched by label, not by input hash: a baseline is
meant to outlive a change of the code or an FMU rebuild (the hash changes then; the report says
so).
"""

from __future__ import annotations

import hashlib
import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from cosim.documents.outputs import make_folder, open_new, refuse_link, write_text
from cosim.errors import CosimError
from cosim.validate.band import SignalComparison, Tolerance, compare_signal, series_problem
from cosim.validate.criteria import resolve_signal
from cosim.validate.owner import claim_folder

INDEX = "baseline.json"
FORMAT = 1


@dataclass(frozen=True)
class BaselineSpec:
    """The suite's ``baseline:`` block: extra signals to keep and the band's tolerances."""

    signals: tuple[str, ...] = ()
    tolerance: Tolerance = field(default_factory=Tolerance)


@dataclass(frozen=True)
class RunComparison:
    """A run against its baseline: ``status`` pass / fail / error, the reason, per-signal details."""

    status: str
    message: str
    signals: tuple[SignalComparison, ...] = ()
    baseline_frame: Any = None  # the baseline's DataFrame (for the report's overlay plot)
    tolerance: Tolerance = field(default_factory=Tolerance)


class BaselineError(CosimError):
    """A baseline folder that cannot be read (missing, another format, a torn file)."""


def slug(label: str) -> str:
    """A file name for a run label: its readable characters (others become ``_``, at most 120)
    and a hash of the whole label, so two labels never share a file."""
    readable = re.sub(r"[^A-Za-z0-9._=,+-]", "_", label)[:120] or "run"
    return f"{readable}-{hashlib.sha256(label.encode()).hexdigest()[:8]}"


def signals_to_keep(criteria, spec: BaselineSpec, columns: list[str]) -> list[str]:
    """The recorded columns a baseline keeps: the criteria's signals and the ``baseline`` list
    (CriterionError for a name that is not recorded or ambiguous)."""
    names: list[str] = []
    for criterion in criteria:
        for name in criterion.signals:
            names.append(resolve_signal(name, columns))
    for name in spec.signals:
        names.append(resolve_signal(name, columns))
    return [n for n in dict.fromkeys(names) if n != "time"]


class BaselineWriter:
    """Writes a baseline run by run (as the suite's outcomes arrive) and the index at the end."""

    def __init__(self, folder: Path | str, suite, versions: dict[str, str]):
        self.folder = Path(folder)
        claim_folder(self.folder, suite, "baseline", "--save-baseline")  # another suite's: refused, never mixed
        make_folder(self.folder / "runs", inside=self.folder)  # no link at runs/ (nor at the files)
        # an interrupted save must not leave an old index pointing at files this one rewrote:
        # until close() the folder holds no baseline
        refuse_link(self.folder / INDEX).unlink(missing_ok=True)
        self.suite = suite
        self.index: dict[str, Any] = {
            "format": FORMAT, "suite": suite.name, "suite_file": str(suite.file), "versions": versions,
            "tolerance": vars(suite.baseline.tolerance), "runs": {}}

    def add(self, task, frame, metadata: dict[str, Any]) -> None:
        columns = list(frame.columns)
        keep = signals_to_keep([c for c in self.suite.criteria if c.applies_to(task.axes)], self.suite.baseline,
                               columns)
        name = f"runs/{slug(task.label)}.parquet"
        numeric = [c for c in keep if frame[c].dtype.kind in "fiub"]  # a String or Binary column has no band
        with open_new(self.folder / name, "wb") as stream:
            frame[["time", *numeric]].to_parquet(stream, index=False)
        keep = numeric
        self.index["runs"][task.label] = {
            "file": name, "digest": task.digest, "signals": keep, "rows": int(len(frame)),
            "stop": float(frame["time"].iloc[-1]) if len(frame) else None,
            "fmus": {k: v.get("sha256") for k, v in (metadata.get("fmus") or {}).items()},
            "versions": metadata.get("versions", {})}

    def close(self) -> None:
        write_text(self.folder / INDEX, json.dumps(self.index, indent=1, sort_keys=True) + "\n")


class Baseline:
    """A baseline folder, read: :meth:`compare` a run's results against its entry."""

    def __init__(self, folder: Path | str):
        self.folder = Path(folder)
        path = self.folder / INDEX
        if not path.is_file():
            raise BaselineError(f"{self.folder} holds no baseline ({INDEX} not found): write one with "
                                f"'cosim validate SUITE --save-baseline {self.folder}'")
        try:
            self.index = json.loads(path.read_text(encoding="utf-8"))
        except ValueError as exc:
            raise BaselineError(f"{path}: not a baseline index ({exc})") from None
        if self.index.get("format") != FORMAT:
            raise BaselineError(f"{path}: baseline format {self.index.get('format')!r}, this cosim reads {FORMAT}")

    def frame(self, label: str):
        import pandas as pd

        entry = self.index["runs"][label]
        return pd.read_parquet(self.folder / entry["file"])

    def compare(self, label: str, digest: str, frame, tolerance: Tolerance) -> RunComparison:
        entry = self.index["runs"].get(label)
        if entry is None:
            return RunComparison("error", f"no baseline for this run in {self.folder} (saved runs: "
                                          f"{len(self.index['runs'])}; a run added since the baseline was saved?)")
        try:
            reference = self.frame(label)
        except Exception as exc:  # noqa: BLE001 - pyarrow's errors for a torn file are not one type
            return RunComparison("error", f"baseline file {entry['file']} unreadable: {exc}")
        return compare_frames(reference, frame, entry["signals"], tolerance,
                              note="" if digest == entry["digest"] else " (its inputs changed since the baseline)")


def compare_frames(reference, frame, signals: list[str], tolerance: Tolerance, note: str = "",
                   names: tuple[str, str] = ("the baseline", "this run")) -> RunComparison:
    """Every signal of ``frame`` against ``reference`` within the band, and the run's span;
    ``names``: how messages call the two (``cosim diff``: A and B).

    ``error`` when a side cannot be compared (no time column, NaN or unsorted times, a time
    repeated beyond an event: :func:`~cosim.validate.band.series_problem`) or a signal is text;
    ``fail`` when a signal is missing on one side, the two start or end at different times (the
    samples the reference does not cover are never judged inside the band) or a sample is
    outside the band."""
    for data, name in ((reference, names[0]), (frame, names[1])):
        if "time" not in data.columns:
            return RunComparison("error", f"{name} has no 'time' column", (), reference, tolerance)
        if data["time"].dtype.kind not in "fiu":
            return RunComparison("error", f"{name} cannot be compared: its time column is not numeric "
                                          f"(first value {data['time'].iloc[0]!r})" if len(data) else
                                 f"{name} cannot be compared: it has no samples", (), reference, tolerance)
        problem = series_problem(data["time"].to_numpy(dtype=float))
        if problem:
            return RunComparison("error", f"{name} cannot be compared: {problem}", (), reference, tolerance)
        text = [s for s in signals if s in reference.columns and s in frame.columns and data[s].dtype.kind not in "fiub"]
        if text:
            return RunComparison("error", f"not numeric in {name} (no band for text): {', '.join(text)}", (),
                                 reference, tolerance)
    problems = [f"not in {name}: {', '.join(missing)}" for data, name in ((reference, names[0]), (frame, names[1]))
                if (missing := [s for s in signals if s not in data.columns])]
    t, t_ref = frame["time"].to_numpy(dtype=float), reference["time"].to_numpy(dtype=float)
    slack = max(tolerance.time, 1e-9)
    for end, word in ((0, "starts"), (-1, "ends")):
        if abs(t[end] - t_ref[end]) > slack:
            problems.append(f"{names[1]} {word} at t = {t[end]:g} s, {names[0]} at {t_ref[end]:g} s")
    covered = (t >= t_ref[0] - 1e-9) & (t <= t_ref[-1] + 1e-9)  # the band judges only what the reference spans
    both = [s for s in signals if s in reference.columns and s in frame.columns]
    results = () if not covered.any() else tuple(
        compare_signal(s, t[covered], frame[s].to_numpy(dtype=float)[covered], t_ref,
                       reference[s].to_numpy(dtype=float), tolerance) for s in both)
    problems += [r.describe() for r in results if not r.passed]
    band = f"rel {tolerance.rel:g}, abs {tolerance.abs:g}, time {tolerance.time:g} s"
    if problems:
        return RunComparison("fail", "; ".join(problems) + f" (band: {band}){note}", results, reference, tolerance)
    return RunComparison("pass", f"{len(signals)} signals inside the band ({band}){note}", results, None,
                         tolerance)  # no frame kept: nothing to plot


def worst_excess(comparison: RunComparison) -> float:
    """The verdict's value: the largest distance outside the band over the signals (0 inside)."""
    return float(max((s.worst for s in comparison.signals), default=0.0)) if comparison.signals else float(np.nan)
