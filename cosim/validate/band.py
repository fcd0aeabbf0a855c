"""A tolerance band around a baseline signal, and whether a new run's signal stays inside it.

The band follows the FMI Cross-Check's validation (``fmpy.util.validate_signal``: a band around
the reference, widened in time so that an event a little early or late does not fail) with the
three tolerances named and explicit:

* value: ``tol(t) = abs + rel |y_ref(t)|`` (``abs`` in the signal's unit, ``rel`` a fraction);
* time: ``time`` [s], the shift an event may have: the band at ``t`` spans the reference over
  ``[t - time, t + time]``::

      lower(t) = min_{|s - t| <= time} (y_ref(s) - tol(s)),   upper(t) = max_{|s - t| <= time} (y_ref(s) + tol(s))

The reference is taken on the new run's time grid (linear interpolation, exact where the grids
agree), the window on that grid (``time`` rounded to whole samples). A sample outside
``[lower, upper]`` is an outlier; the comparison reports, per signal, how many there are, the
first and last time, and the largest distance outside the band.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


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
        return (f"{self.signal}: {self.outliers} of {self.samples} samples outside the band {span}, "
                f"up to {self.worst:.4g} beyond it")


def band(t: np.ndarray, y_ref: np.ndarray, tolerance: Tolerance) -> tuple[np.ndarray, np.ndarray]:
    """``(lower, upper)`` of the band on the grid ``t`` around ``y_ref`` (given on ``t``)."""
    from scipy.ndimage import maximum_filter1d, minimum_filter1d

    width = tolerance.abs + tolerance.rel * np.abs(y_ref)
    lower, upper = y_ref - width, y_ref + width
    if tolerance.time > 0 and t.size > 1:
        step = float(np.median(np.diff(t)))
        half = int(round(tolerance.time / step)) if step > 0 else 0
        if half > 0:
            lower = minimum_filter1d(lower, 2 * half + 1, mode="nearest")
            upper = maximum_filter1d(upper, 2 * half + 1, mode="nearest")
    return lower, upper


def compare_signal(signal: str, t: np.ndarray, y: np.ndarray, t_ref: np.ndarray, y_ref: np.ndarray,
                   tolerance: Tolerance) -> SignalComparison:
    """``y(t)`` against the band around ``y_ref(t_ref)``; the times both cover are compared."""
    t, y = np.asarray(t, dtype=float), np.asarray(y, dtype=float)
    t_ref, y_ref = np.asarray(t_ref, dtype=float), np.asarray(y_ref, dtype=float)
    inside = (t >= t_ref[0] - 1e-9) & (t <= t_ref[-1] + 1e-9)
    t, y = t[inside], y[inside]
    lower, upper = band(t, np.interp(t, t_ref, y_ref), tolerance)
    distance = np.maximum(lower - y, y - upper)
    distance = np.where(np.isnan(y), np.inf, distance)  # a NaN is never inside
    out = distance > 0
    times = t[out]
    return SignalComparison(signal, int(t.size), int(out.sum()), float(times[0]) if times.size else None,
                            float(times[-1]) if times.size else None, float(max(distance.max(initial=0.0), 0.0)))
