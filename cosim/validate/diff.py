"""``cosim diff A B``: two results folders compared within a tolerance band (:mod:`.band`).

Every signal of either side is compared unless ``--signals`` chooses: a signal on one side only
fails the diff (it is listed), as does a time span of B that A does not cover. A side that cannot
be read (an empty or junk file, a folder without results), has no numeric ``time`` column or
times that are no time series is a :class:`~cosim.errors.CosimError` naming it.
"""

from __future__ import annotations

import os
from pathlib import Path

from cosim.documents.outputs import refuse_link, save_figure
from cosim.errors import CosimError
from cosim.validate.band import Tolerance
from cosim.validate.baseline import RunComparison, compare_frames
from cosim.validate.criteria import CriterionError, resolve_signal


class DiffError(CosimError):
    """``cosim diff`` cannot compare: an unreadable side, no such signal, an unusable plot path."""


def diff_results(a: Path | str, b: Path | str, signals: list[str] | None, rel: float, abs_: float, time: float,
                 plot: Path | str | None = None) -> tuple[RunComparison, str]:
    """B's signals against A's (every signal either has, or ``signals``); the comparison and a
    table of one line per signal; with ``plot``, the overlay PNG when outside the band."""
    try:
        tolerance = Tolerance(rel, abs_, time)
    except ValueError as exc:
        raise DiffError(str(exc)) from None
    if plot:
        check_plot_path(plot)
    fa, fb = read_side(a), read_side(b)
    for frame, name in ((fa, a), (fb, b)):
        if "time" not in frame.columns:
            raise DiffError(f"{name}: no 'time' column (columns: {', '.join(map(str, frame.columns[:8]))})")
    chosen = _chosen(fa, fb, signals, a, b)
    comparison = compare_frames(fa, fb, chosen, tolerance, names=(f"A ({a})", f"B ({b})"))
    if comparison.status == "error":
        raise DiffError(comparison.message)
    if plot and comparison.status == "fail":
        from cosim.validate.figures import baseline_figure

        save_figure(baseline_figure(fb, comparison), plot, dpi=110)
    one_sided = [s for s in chosen if s not in fa.columns or s not in fb.columns]
    text = [] if signals else [c for c in fa.columns if c != "time" and _text_on_both(c, fa, fb)]
    return comparison, _table(comparison, one_sided, text, fa)


def read_side(folder: Path | str):
    """The results of one side (a run folder or a results file); DiffError when there are none
    or they cannot be read as a table (an empty file, a junk Parquet file, binary bytes)."""
    from cosim.report.results import read_results

    try:
        return read_results(folder)
    except FileNotFoundError:
        raise DiffError(f"{folder}: no results (results.csv or results.parquet) found") from None
    except UnicodeDecodeError as exc:
        raise DiffError(f"{folder}: not UTF-8 text (byte {exc.start}): not a results file") from None
    except (ValueError, OSError, TypeError) as exc:  # pandas' EmptyDataError / ParserError, pyarrow's ArrowInvalid
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise DiffError(f"{folder}: cannot be read as results: {first}") from None


def check_plot_path(plot: Path | str) -> None:
    """DiffError unless ``plot`` names a PNG file that can be written (checked before anything
    is compared: a figure that cannot be saved must not wait for the comparison)."""
    path = Path(plot)
    if path.suffix.lower() != ".png":
        raise DiffError(f"--plot {plot}: the overlay is a PNG image: give a file name ending in .png")
    folder = path.parent
    refuse_link(path)  # LinkedOutputError now, not after the comparison
    if path.is_dir():
        raise DiffError(f"--plot {plot}: it is a folder; give a file name ending in .png")
    if not folder.is_dir():
        raise DiffError(f"--plot {plot}: the folder {folder} does not exist")
    if not os.access(folder, os.W_OK | os.X_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise DiffError(f"--plot {plot}: not writable")


def _chosen(fa, fb, signals: list[str] | None, a, b) -> list[str]:
    """The signals to compare: ``signals`` (each found on either side) or every column but time
    of A and then of B, except those that are text on both sides (no band for text)."""
    columns = list(dict.fromkeys([*map(str, fa.columns), *map(str, fb.columns)]))
    if signals:
        try:
            return list(dict.fromkeys(resolve_signal(s, columns) for s in signals))
        except CriterionError as exc:
            raise DiffError(f"{exc} (neither in {a} nor in {b})") from None
    chosen = [c for c in columns if c != "time" and not _text_on_both(c, fa, fb)]
    if not chosen:
        raise DiffError(f"{a} and {b} have no numeric signal to compare")
    return chosen


def _text_on_both(column: str, fa, fb) -> bool:
    return all(column in f.columns and f[column].dtype.kind not in "fiub" for f in (fa, fb))


def _table(comparison: RunComparison, one_sided: list[str], text: list[str], fa) -> str:
    """One line per signal: inside or outside the band, on one side only, or text (no band)."""
    names = [s.signal for s in comparison.signals] + one_sided + text
    width = max((len(n) for n in names), default=6)
    lines = []
    for s in comparison.signals:
        where = "-" if s.passed else (f"{s.first:g}" if s.first == s.last else f"{s.first:g}..{s.last:g}")
        lines.append(f"{s.signal:<{width}}  {'ok' if s.passed else 'OUTSIDE':<7}  {s.outliers:>6} of {s.samples:<6} "
                     f"t = {where:<14} {s.worst:.4g}")
    for name in one_sided:
        lines.append(f"{name:<{width}}  {'MISSING':<7}  only in {'A' if name in fa.columns else 'B'}")
    for name in text:
        lines.append(f"{name:<{width}}  {'-':<7}  text on both sides: not compared (a band needs numbers)")
    return "\n".join(lines)
