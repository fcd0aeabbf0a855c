"""A tolerance band around a baseline signal, and whether a new run's signal stays inside it.

The band follows the FMI Cross-Check's validation (``fmpy.util.validate_signal``: a band around
the reference, widened in time so that an event a little early or late does not fail) with the
three tolerances named and explicit:

* value: ``tol(t) = abs + rel |y_ref(t)|`` (``abs`` in the signal's unit, ``rel`` a fraction);
* time: ``time`` [s], the shift an event may have: the band at ``t`` spans the reference over
  ``[t - time, t + time]``::

      lower(t) = min_{|s - t| <= time} (y_ref(s) - tol(s)),   upper(t) = max_{|s - t| <= time} (y_ref(s) + tol(s))

The reference is taken on the new run's time grid (sample by sample where the grids agree,
repeated event times included; else by linear interpolation), the window in time on that grid
(the samples within ``+-time``). A NaN matches a NaN and nothing else. A sample outside
``[lower, upper]`` is an outlier; the comparison reports, per signal, how many there are, the
first and last time, and the largest distance outside the band.

A reference judges only what it covers, so it is checked first (:func:`check_reference`): its
times are finite and non-decreasing, no time holds more than two rows (an event's left and right
limits), and it spans the compared series' times (``[t[0], t[-1]]``, to 1 ns). A reference that
fails is an :class:`InvalidSeriesError`, never a pass: 501 samples at ``t = 0`` would otherwise
"cover" nothing and leave nothing outside the band.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cosim.errors import CosimError

MAX_ROWS_AT_ONE_TIME = 2  # an event's left and right limits; more is a repeated row
SPAN_SLACK = 1e-9  # [s] (relative to |t| above 1 s): a reference's end may differ from the series' by this


class InvalidSeriesError(CosimError, ValueError):
    """A time series that cannot be compared: NaN or unsorted times, a time repeated beyond an
    event, or a reference that does not span the compared times."""


@dataclass(frozen=True)
class Tolerance:
    """Band widths: ``rel`` (fraction of |y_ref|), ``abs`` (signal unit), ``time`` [s] (>= 0)."""

    rel: float = 1e-3
    abs: float = 1e-6
    time: float = 0.0

    def __post_init__(self):
        for name in ("rel", "abs", "time"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"tolerance '{name}' must be a finite number >= 0, got {value}")


@dataclass(frozen=True)
class SignalComparison:
    """One signal against its baseline: ``outliers`` samples outside the band (of ``samples``)."""

    signal: str
    samples: int
    outliers: int
    first: float | None  # time of the first and the last outlier [s]
    last: float | None
    worst: float  # largest distance outside the band, in the signal's unit (0 inside)

    @property
    def passed(self) -> bool:
        return self.outliers == 0

    def describe(self) -> str:
        if self.passed:
            return f"{self.signal}: inside the band ({self.samples} samples)"
        span = f"at t = {self.first:g} s" if self.first == self.last else f"for t in [{self.first:g}, {self.last:g}] s"
        beyond = "with a NaN against a number" if math.isinf(self.worst) else f"up to {self.worst:.4g} beyond it"
        return f"{self.signal}: {self.outliers} of {self.samples} samples outside the band {span}, {beyond}"


def series_problem(t: np.ndarray) -> str | None:
    """Why the times ``t`` [s] are no time series (None when they are): empty, not finite, not
    in order, or one time held by more than :data:`MAX_ROWS_AT_ONE_TIME` rows."""
    t = np.asarray(t, dtype=float)
    if t.size == 0:
        return "it has no samples"
    bad = ~np.isfinite(t)
    if bad.any():
        return f"its time column holds {t[bad][0]} (row {int(np.argmax(bad)) + 1})"
    back = np.diff(t) < 0
    if back.any():
        row = int(np.argmax(back)) + 1
        return f"its times are not in order (t = {t[row - 1]:g} s, then {t[row]:g} s at row {row + 1})"
    times, counts = np.unique(t, return_counts=True)
    if counts.max() > MAX_ROWS_AT_ONE_TIME:
        at = int(np.argmax(counts))
        return (f"t = {times[at]:g} s is held by {counts[at]} rows (at most {MAX_ROWS_AT_ONE_TIME}: an "
                f"event's values before and after)")
    return None


def span_problem(t_ref: np.ndarray, t: np.ndarray, compared: str = "the compared series") -> str | None:
    """Why the (valid) reference times ``t_ref`` do not span the times ``t`` (None when they do)."""
    first, last = float(t[0]), float(t[-1])
    if t_ref[0] > first + SPAN_SLACK * max(1.0, abs(first)) or t_ref[-1] < last - SPAN_SLACK * max(1.0, abs(last)):
        return (f"it covers t in [{t_ref[0]:g}, {t_ref[-1]:g}] s, {compared} [{first:g}, {last:g}] s: "
                f"samples without a reference would go unjudged")
    return None


def check_reference(t_ref: np.ndarray, t: np.ndarray, what: str = "the reference",
                    compared: str = "the compared series") -> None:
    """InvalidSeriesError unless ``t_ref`` is a time series that spans the time series ``t``
    (both [s]); ``what`` and ``compared`` name the two in the message."""
    t_ref, t = np.asarray(t_ref, dtype=float), np.asarray(t, dtype=float)
    for times, name in ((t_ref, what), (t, compared)):
        problem = series_problem(times)
        if problem:
            raise InvalidSeriesError(f"{name} cannot be compared: {problem}")
    problem = span_problem(t_ref, t, compared)
    if problem:
        raise InvalidSeriesError(f"{what} cannot judge {compared}: {problem}")


def band(t: np.ndarray, y_ref: np.ndarray, tolerance: Tolerance) -> tuple[np.ndarray, np.ndarray]:
    """``(lower, upper)`` of the band on the grid ``t`` around ``y_ref`` (given on ``t``); the
    time window is taken in time, so an irregular grid (fine steps around events, coarse ones
    between) gets the same ``+-time`` everywhere."""
    width = tolerance.abs + tolerance.rel * np.abs(y_ref)
    lower, upper = y_ref - width, y_ref + width
    if tolerance.time > 0 and t.size > 1:
        first = np.searchsorted(t, t - tolerance.time - 1e-12, side="left")
        last = np.searchsorted(t, t + tolerance.time + 1e-12, side="right")  # exclusive
        lower = _window_extreme(lower, first, last, np.fmin)
        upper = _window_extreme(upper, first, last, np.fmax)
    return lower, upper


def _window_extreme(values: np.ndarray, first: np.ndarray, last: np.ndarray, pick) -> np.ndarray:
    """``pick`` (np.fmin / np.fmax: NaN-ignoring) over ``values[first[i]:last[i]]`` for every
    ``i``, by a sparse table: O(n log n) for any window lengths."""
    table = [values]
    length = 1
    while 2 * length <= int((last - first).max()):
        previous = table[-1]
        table.append(pick(previous[:-length], previous[length:]))
        length *= 2
    span = last - first
    level = np.floor(np.log2(np.maximum(span, 1))).astype(int)
    out = np.empty_like(values)
    for j, row in enumerate(table):  # each sample's window = two overlapping blocks of 2^level
        at = level == j
        if at.any():
            size = 1 << j
            out[at] = pick(row[first[at]], row[last[at] - size])
    return out


def compare_signal(signal: str, t: np.ndarray, y: np.ndarray, t_ref: np.ndarray, y_ref: np.ndarray,
                   tolerance: Tolerance) -> SignalComparison:
    """``y(t)`` against the band around ``y_ref(t_ref)``. The reference must span ``t``
    (:func:`check_reference`: InvalidSeriesError otherwise). On the same grid the samples are
    compared one to one (repeated times of events included); otherwise the reference is
    interpolated. A NaN matches a NaN; against a number it is out."""
    t, y = np.asarray(t, dtype=float), np.asarray(y, dtype=float)
    t_ref, y_ref = np.asarray(t_ref, dtype=float), np.asarray(y_ref, dtype=float)
    check_reference(t_ref, t, f"the reference of {signal}", f"{signal}")
    if t.shape == t_ref.shape and np.array_equal(t, t_ref):
        reference = y_ref
    else:
        reference = np.interp(t, t_ref, y_ref)
    lower, upper = band(t, reference, tolerance)
    with np.errstate(invalid="ignore"):
        distance = np.maximum(lower - y, y - upper)
    both_nan = np.isnan(y) & np.isnan(reference)
    distance = np.where(both_nan, 0.0, np.where(np.isnan(distance), np.inf, distance))
    out = distance > 0
    times = t[out]
    return SignalComparison(signal, int(t.size), int(out.sum()), float(times[0]) if times.size else None,
                            float(times[-1]) if times.size else None, float(max(distance.max(initial=0.0), 0.0)))
