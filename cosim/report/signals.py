"""Step-response figures of one recorded signal, shared by run metrics and suite criteria.

Each takes the samples as arrays (``t`` in s) and returns NaN when a sample is not finite.
"""

from __future__ import annotations

import math

import numpy as np


def settling_time_of(t: np.ndarray, x: np.ndarray, target: float, band: float) -> float:
    """Time [s] from ``t[0]`` after which ``|x - target| <= band`` holds to the end (inf: never)."""
    if not np.isfinite(x).all():
        return math.nan
    outside = np.abs(x - target) > band
    if not outside.any():
        return 0.0
    last = int(np.flatnonzero(outside)[-1])
    return math.inf if last == len(x) - 1 else float(t[last + 1] - t[0])


def overshoot_of(x: np.ndarray, target: float) -> float:
    """Largest excursion of ``x`` past ``target`` in the direction of travel from ``x[0]``."""
    if not np.isfinite(x).all():
        return math.nan
    if x[0] <= target:
        return float(max(0.0, np.max(x) - target))
    return float(max(0.0, target - np.min(x)))


def time_above(t: np.ndarray, x: np.ndarray, bound: float) -> float:
    """Time [s] during which ``x > bound`` (sample-and-hold from each sample to the next)."""
    if not np.isfinite(x).all():
        return math.nan
    if len(t) < 2:
        return 0.0
    dt = np.diff(t)
    return float(np.sum(dt[x[:-1] > bound]))
