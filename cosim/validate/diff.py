"""``cosim diff A B``: two results folders compared within a tolerance band (:mod:`.band`)."""

from __future__ import annotations

from pathlib import Path

from cosim.errors import CosimError
from cosim.validate.band import Tolerance
from cosim.validate.baseline import RunComparison, compare_frames
from cosim.validate.criteria import resolve_signal


def diff_results(a: Path | str, b: Path | str, signals: list[str] | None, rel: float, abs_: float, time: float,
                 plot: Path | str | None = None) -> tuple[RunComparison, str]:
    """B's signals against A's (every numeric signal both have, or ``signals``); the comparison
    and a table of one line per signal; with ``plot``, the overlay PNG when outside the band."""
    from cosim.report.results import read_results

    try:
        tolerance = Tolerance(rel, abs_, time)
    except ValueError as exc:
        raise CosimError(str(exc)) from None
    frames = []
    for folder in (a, b):
        try:
            frames.append(read_results(folder))
        except FileNotFoundError:
            raise CosimError(f"{folder}: no results (results.csv or results.parquet) found") from None
    fa, fb = frames
    for frame, name in ((fa, a), (fb, b)):
        if "time" not in frame.columns:
            raise CosimError(f"{name}: no 'time' column (columns: {', '.join(map(str, frame.columns[:8]))})")
    common = [c for c in fa.columns if c in fb.columns and c != "time" and fa[c].dtype.kind in "fiub"
              and fb[c].dtype.kind in "fiub"]
    try:
        chosen = [resolve_signal(s, list(fa.columns)) for s in signals] if signals else common
    except ValueError as exc:
        raise CosimError(str(exc)) from None
    if not chosen:
        raise CosimError(f"{a} and {b} have no numeric signal in common")
    comparison = compare_frames(fa, fb, chosen, tolerance, names=("A", "B"))
    if plot and comparison.status == "fail":
        from cosim.validate.figures import baseline_figure

        baseline_figure(fb, comparison).savefig(plot, dpi=110)
    return comparison, _table(comparison)


def _table(comparison: RunComparison) -> str:
    width = max((len(s.signal) for s in comparison.signals), default=6)
    lines = []
    for s in comparison.signals:
        where = "-" if s.passed else (f"{s.first:g}" if s.first == s.last else f"{s.first:g}..{s.last:g}")
        lines.append(f"{s.signal:<{width}}  {'ok' if s.passed else 'OUTSIDE':<7}  {s.outliers:>6} of {s.samples:<6} "
                     f"t = {where:<14} {s.worst:.4g}")
    return "\n".join(lines)
