"""The allowed values of a numeric controller parameter, declared on its config field.

A config dataclass declares the range of each numeric field with :func:`ranged`::

    kp: float = ranged(0.8, ">= 0")                       # [1/s]
    Ks: float = ranged(0.5, "[0, 1]")
    ny: int = ranged(20, "[1, 1000]", why="the condensed QP's matrices grow with ny^2")
    u_max: float = ranged(3.0, "(-inf, inf]")             # +inf: no upper bound
    u_initial: float = ranged(0.0)                        # any finite number

A range is an interval in the usual notation (``[a, b]``, ``(a, b]``, ...) or one bound (``> a``,
``>= a``, ``< b``, ``<= b``). Only an end closed at infinity (``[0, inf]``) admits an infinite
value, and NaN is in no range: a float field without a declared range takes any *finite* number.
The range of a ``float | None`` field applies when it is not None, a tuple's to each element.

:func:`controllers.base.make_config` checks every value it is given against its field's range,
and the configs' ``__post_init__`` call :func:`controllers.base.check_ranges`, so a config built
directly in Python is held to the same ranges.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import numbers
import re
from dataclasses import dataclass
from typing import Any

RANGE = "controllers.range"  # the key of a field's Range in its dataclass metadata
INT32_MAX = 2**31 - 1  # integer parameters end up in C ints (OSQP, the native FMUs)

_BOUND = re.compile(r"^\s*(>=|>|<=|<)\s*(\S+)\s*$")
_INTERVAL = re.compile(r"^\s*([\[(])\s*([^,\s]+)\s*,\s*([^\])\s]+)\s*([\])])\s*$")


@dataclass(frozen=True)
class Range:
    """A set of real numbers: ``low`` .. ``high``, each end open or closed; ``why`` says what the
    bound protects (shown in the message when a value is outside)."""

    low: float = -math.inf
    high: float = math.inf
    low_closed: bool = False
    high_closed: bool = False
    why: str = ""

    @classmethod
    def parse(cls, text: str, why: str = "") -> Range:
        """``"[0, 1]"``, ``"(0, inf)"``, ``"> 0"``, ``">= 1"``, ``"<= 0"``; ValueError otherwise."""
        bound = _BOUND.match(text)
        if bound:
            op, value = bound.group(1), float(bound.group(2))
            if op.startswith(">"):
                return cls(value, math.inf, op == ">=", False, why)
            return cls(-math.inf, value, False, op == "<=", why)
        interval = _INTERVAL.match(text)
        if not interval:
            raise ValueError(f"cannot read the range {text!r}; write it like '[0, 1]' or '> 0'")
        left, low, high, right = interval.groups()
        return cls(float(low), float(high), left == "[", right == "]", why)

    def __post_init__(self):
        if math.isnan(self.low) or math.isnan(self.high) or not self.low <= self.high:
            raise ValueError(f"empty range {self}")

    def contains(self, value: float) -> bool:
        """Whether ``value`` (an int or a float; NaN never) lies in the range."""
        if value != value:  # NaN, of any float type (numpy's scalars too)
            return False
        above = value >= self.low if self.low_closed else value > self.low
        below = value <= self.high if self.high_closed else value < self.high
        return above and below

    def describe(self, integer: bool = False) -> str:
        """``a finite number >= 0``, ``an integer in [1, 1000]``, ``in (-inf, inf]``: what the
        message says a value must be."""
        kind = "an integer" if integer else "a finite number"
        infinite_end = (self.low == -math.inf and self.low_closed) or (self.high == math.inf and self.high_closed)
        if infinite_end or (math.isfinite(self.low) and math.isfinite(self.high)):
            return f"{'an integer' if integer else 'a number'} in {self}"
        if math.isfinite(self.low):
            return f"{kind} {'>=' if self.low_closed else '>'} {_number(self.low)}"
        if math.isfinite(self.high):
            return f"{kind} {'<=' if self.high_closed else '<'} {_number(self.high)}"
        return kind

    def __str__(self) -> str:
        return (f"{'[' if self.low_closed else '('}{_number(self.low)}, "
                f"{_number(self.high)}{']' if self.high_closed else ')'}")


FINITE = Range()  # the range of a float field that declares none


def _number(x: float) -> str:
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return str(int(x)) if float(x).is_integer() and abs(x) < 1e16 else repr(float(x))


def shown(value: Any) -> str:
    """``value`` for a message: an integer of more than 20 digits by its first digits and length
    (a 401-digit number is not printed whole)."""
    if isinstance(value, int) and not isinstance(value, bool):
        digits = str(abs(value)) if value.bit_length() < 13000 else None
        if digits is None:
            return f"an integer of about {int(value.bit_length() * 0.30103) + 1} digits"
        if len(digits) > 20:
            return f"{'-' if value < 0 else ''}{digits[:6]}... ({len(digits)} digits)"
    return repr(value)


REQUIRED = dataclasses.MISSING  # the default of a field that has none: ranged(REQUIRED, "> 0")


def ranged(default: Any, allowed: str | Range = "", *, why: str = "") -> Any:
    """A dataclass field with ``default`` (:data:`REQUIRED`: none) whose values must lie in
    ``allowed`` (a :class:`Range`, its text, or ``""``: any finite number)."""
    if isinstance(allowed, Range):
        declared = dataclasses.replace(allowed, why=why) if why else allowed
    else:
        declared = Range.parse(allowed, why) if allowed else dataclasses.replace(FINITE, why=why)
    return dataclasses.field(default=default, metadata={RANGE: declared})


def declared_range(config_cls: type, name: str) -> Range:
    """The range field ``name`` of ``config_cls`` declares (:data:`FINITE` if none): a config that
    passes its fields on to a smaller one declares them with the smaller one's ranges."""
    field = {f.name: f for f in dataclasses.fields(config_cls)}[name]
    return field.metadata.get(RANGE, FINITE)


@functools.lru_cache(maxsize=None)
def field_ranges(config_cls: type) -> dict[str, Range]:
    """Field name -> its declared range (or :data:`FINITE`), for every field set at construction."""
    return {f.name: f.metadata.get(RANGE, FINITE) for f in dataclasses.fields(config_cls) if f.init}


def value_problem(name: str, value: Any, allowed: Range) -> str | None:
    """Why ``value`` of parameter ``name`` is outside ``allowed``, or None. Numbers are checked
    (a tuple's elements one by one); None, booleans, strings and other values pass."""
    items = value if isinstance(value, (tuple, list)) else (value,)
    for index, item in enumerate(items):
        if isinstance(item, bool) or not isinstance(item, numbers.Real) or allowed.contains(item):
            continue  # numbers.Real: numpy's scalars too (np.float32('nan') is no float)
        where = f"{name}[{index}]" if isinstance(value, (tuple, list)) else name
        why = f" ({allowed.why})" if allowed.why else ""
        return (f"parameter '{where}' must be {allowed.describe(isinstance(item, numbers.Integral))}, "
                f"got {shown(item)}{why}")
    return None
