"""Simulation time as integer ticks.

A tick is one nanosecond (``TICKS_PER_SECOND = 10**9``), as in libcosim. The master algorithm
counts time only in ticks: the communication point of step ``k`` is ``start + k * step`` computed
in integers, so there is no floating-point drift however many steps are taken (10^6 steps of
0.1 s end at exactly 100000 s). Seconds appear only at the boundary: when a time is handed to an
FMU or a controller (:func:`to_seconds`) and when a run file is read (:func:`to_ticks`).

Conversion: :func:`to_ticks` converts through the decimal representation of the float
(``Fraction(repr(x))``), so ``0.1`` becomes exactly 100_000_000 ticks rather than the binary
float's 100_000_000.0000000055... A value that is not a whole number of nanoseconds (e.g.
1e-10 s) is rejected, never rounded, because it would make step ratios inexact.
:func:`to_seconds` returns the float nearest to ``ticks / 10^9``.
"""

from __future__ import annotations

import math
from fractions import Fraction

TICKS_PER_SECOND = 10**9


class TimeResolutionError(ValueError):
    """A time in seconds is not a whole number of ticks (nanoseconds)."""


def to_ticks(seconds: float | int | str | Fraction) -> int:
    """Convert seconds to ticks; raises :class:`TimeResolutionError` below 1 ns resolution and
    ValueError for a value that is not a finite number of seconds."""
    if isinstance(seconds, float) and not math.isfinite(seconds):
        raise ValueError(f"a time must be a finite number of seconds, got {seconds}")
    try:
        exact = Fraction(repr(seconds)) if isinstance(seconds, float) else Fraction(seconds)
    except (ValueError, TypeError, ZeroDivisionError):
        raise ValueError(f"a time must be a number of seconds, got {seconds!r}") from None
    ticks = exact * TICKS_PER_SECOND
    if ticks.denominator != 1:
        raise TimeResolutionError(f"{seconds} s is not a whole number of nanoseconds")
    return int(ticks)


def to_seconds(ticks: int) -> float:
    """Convert ticks to seconds (the float nearest to ticks / 10^9)."""
    return ticks / TICKS_PER_SECOND


def step_ratio(step_ticks: int, base_ticks: int) -> int | None:
    """``step / base`` if it is a positive integer, else ``None``."""
    if base_ticks <= 0 or step_ticks <= 0 or step_ticks % base_ticks:
        return None
    return step_ticks // base_ticks
