"""Road-condition-adaptive cost weights (paper 1, section 4.3: Tables I and II, eq 12).

Each table maps a road-condition variable (grade ``theta`` [rad] for Table I, slip ratio ``s`` [1]
for Table II) to a row of four priorities, one per cost term (``W1`` speed error, ``W2`` speed
increment, ``W3`` input, ``W4`` input increment). Priorities are LS (less important), IM
(important), VR (very important); the paper gives no numbers, so each priority has a numeric
*score* (default LS = 1, IM = 2, VR = 3) and each row is divided by its sum:

.. math::

    W_{1i}(\\theta) = \\frac{\\mathrm{score}(p_i(\\theta))}{\\sum_j \\mathrm{score}(p_j(\\theta))}, \\quad
    W_{2i}(s) \\text{ likewise}, \\quad
    W_i = \\frac{K_s W_{1i}(\\theta) + (1 - K_s) W_{2i}(s)}
               {\\sum_j K_s W_{1j}(\\theta) + (1 - K_s) W_{2j}(s)} .

(The final normalisation is a no-op for normalised rows; it is kept so that ``sum W = 1`` holds by
construction, as the paper requires.)

Rows are intervals written in the usual notation, ``[a, b)`` closed on the left and open on the
right, etc.; each row states its own boundary convention. The rows of a table must tile its
domain exactly (no gap, no overlap, shared end points owned by exactly one row); this is checked
when the table is built. Domains: grade ``[-90 deg, 90 deg]``, slip ``[-1, 1]`` (the signed slip
``(R w - v) / max(R w, v)``). A value outside the domain raises
:class:`~controllers.errors.RoadConditionError`.

Default tables, as printed in the paper (our reading of the text extraction):

============  ==========  ==== ==== ==== ====
grade [deg]   road        W11  W12  W13  W14
============  ==========  ==== ==== ==== ====
[-90, -10)    downgrade   LS   LS   VR   VR
[-10, 10]     flat        VR   LS   LS   VR
(10, 90]      upgrade     LS   LS   LS   VR
============  ==========  ==== ==== ==== ====

============  =================  ==== ==== ==== ====
slip [1]      road               W21  W22  W23  W24
============  =================  ==== ==== ==== ====
[-1, 0)       braking            LS   IM   LS   VR
[0, 0.2)      newly constructed  IM   VR   LS   VR
[0.2, 0.5)    dry asphalt        LS   LS   LS   VR
[0.5, 0.8)    snowy / wet        LS   LS   LS   IM
[0.8, 1]      icy                LS   VR   VR   VR
============  =================  ==== ==== ==== ====

The paper's rows are ``theta < -10``, ``-10 <= theta <= 10``, ``theta > 10`` and
``s < 0``, ``0 <= s < 0.2``, ``0.2 <= s < 0.5``, ``0.5 <= s < 0.8``, ``0.8 <= s <= 1``; the
intervals above are exactly these, bounded by the domains.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from controllers.base import ParameterError, check_ranges
from controllers.errors import PolicyTableError, RoadConditionError
from controllers.ranges import ranged

__all__ = [
    "GRADE_DOMAIN_DEG",
    "GRADE_LABELS",
    "GRADE_PRIORITIES",
    "GRADE_ROWS_DEG",
    "PRIORITIES",
    "SLIP_DOMAIN",
    "SLIP_LABELS",
    "SLIP_PRIORITIES",
    "SLIP_ROWS",
    "AdaptiveWeights",
    "Interval",
    "PolicyRow",
    "PolicyTable",
    "PriorityScores",
    "grade_table",
    "slip_table",
]

PRIORITIES = ("LS", "IM", "VR")

_INTERVAL = re.compile(r"^\s*([\[(])\s*([^,\s]+)\s*,\s*([^\])\s]+)\s*([\])])\s*$")


@dataclass(frozen=True)
class Interval:
    """A real interval with its own boundary convention.

    Attributes
    ----------
    lower, upper : float
        End points, ``lower < upper``.
    closed_lower, closed_upper : bool
        Whether each end point belongs to the interval.
    """

    lower: float
    upper: float
    closed_lower: bool = True
    closed_upper: bool = False

    def __post_init__(self):
        if not self.lower < self.upper:
            raise PolicyTableError(f"interval {self} is empty: lower must be below upper")

    @classmethod
    def parse(cls, text: str, convert: Callable[[float], float] = float) -> Interval:
        """Parse ``"[a, b)"``-style notation; ``convert`` maps the numbers (e.g. ``math.radians``)."""
        match = _INTERVAL.match(text)
        if not match:
            raise PolicyTableError(f"cannot read interval {text!r}; write it like '[0.2, 0.5)'")
        left, a, b, right = match.groups()
        try:
            lower, upper = convert(float(a)), convert(float(b))
        except ValueError:
            raise PolicyTableError(f"cannot read the end points of interval {text!r}") from None
        return cls(lower, upper, left == "[", right == "]")

    def contains(self, x: float) -> bool:
        """Whether ``x`` lies in the interval."""
        above = x >= self.lower if self.closed_lower else x > self.lower
        below = x <= self.upper if self.closed_upper else x < self.upper
        return above and below

    def __str__(self) -> str:
        return f"{'[' if self.closed_lower else '('}{self.lower:g}, {self.upper:g}{']' if self.closed_upper else ')'}"


@dataclass(frozen=True)
class PolicyRow:
    """One row of a priority table: an interval of the variable and the four priorities."""

    interval: Interval
    priorities: tuple[str, str, str, str]
    label: str = ""

    def __post_init__(self):
        if len(self.priorities) != 4 or any(p not in PRIORITIES for p in self.priorities):
            raise PolicyTableError(
                f"row {self.label or self.interval} needs 4 priorities from {PRIORITIES}, got {self.priorities}")


def _tiling_problems(domain: Interval, rows: Sequence[PolicyRow]) -> list[str]:
    """Gaps and overlaps of ``rows`` against ``domain`` (empty list when they tile it).

    Rows are sorted by their lower end; ``reach`` is the row that extends furthest so far, so a
    row nested inside another is reported as an overlap with it.
    """
    problems = []
    ordered = sorted(rows, key=lambda r: (r.interval.lower, not r.interval.closed_lower))
    first = ordered[0].interval
    if (first.lower, first.closed_lower) != (domain.lower, domain.closed_lower):
        problems.append(f"the first row {first} does not start at the domain start {domain}")
    reach = first
    for row in ordered[1:]:
        b = row.interval
        if reach.upper < b.lower or (reach.upper == b.lower and not reach.closed_upper and not b.closed_lower):
            problems.append(f"gap between rows {reach} and {b}")
        elif reach.upper > b.lower or (reach.closed_upper and b.closed_lower):
            problems.append(f"overlap between rows {reach} and {b}")
        if (b.upper, b.closed_upper) > (reach.upper, reach.closed_upper):
            reach = b
    if (reach.upper, reach.closed_upper) != (domain.upper, domain.closed_upper):
        problems.append(f"the rows end at {reach}, not at the domain end {domain}")
    return problems


@dataclass(frozen=True)
class PolicyTable:
    """A priority table whose rows tile ``domain`` exactly (checked on construction).

    Attributes
    ----------
    name : str
        Name used in error messages (e.g. ``"Table I (grade)"``).
    domain : Interval
        The whole range of the variable, in the variable's unit.
    rows : tuple of PolicyRow
        Rows, in any order.
    """

    name: str
    domain: Interval
    rows: tuple[PolicyRow, ...]

    def __post_init__(self):
        if not self.rows:
            raise PolicyTableError(f"{self.name} has no rows")
        problems = _tiling_problems(self.domain, self.rows)
        if problems:
            raise PolicyTableError(f"{self.name} does not cover its domain {self.domain} exactly: " + "; ".join(problems))

    def row_index(self, x: float) -> int:
        """Index in ``rows`` of the row that contains ``x``."""
        for i, row in enumerate(self.rows):
            if row.interval.contains(x):
                return i
        raise RoadConditionError(f"{self.name}: value {x!r} is outside the table's domain {self.domain}")


@dataclass(frozen=True)
class PriorityScores:
    """Numeric scores of the priorities; ``0 <= LS <= IM <= VR``, ``VR > 0``."""

    LS: float = ranged(1.0, ">= 0")
    IM: float = ranged(2.0, ">= 0")
    VR: float = ranged(3.0, "> 0")

    def __post_init__(self):
        check_ranges(self)
        if not self.LS <= self.IM <= self.VR:
            raise ParameterError(
                f"priority scores must satisfy 0 <= LS <= IM <= VR and VR > 0, got LS={self.LS}, IM={self.IM}, VR={self.VR}")

    def row_weights(self, priorities: Sequence[str]) -> tuple[float, float, float, float]:
        """Scores of a row divided by their sum."""
        values = [getattr(self, p) for p in priorities]
        total = sum(values)
        if total <= 0:
            raise ParameterError(f"the scores of priorities {tuple(priorities)} sum to zero")
        return tuple(v / total for v in values)


GRADE_DOMAIN_DEG = "[-90, 90]"
SLIP_DOMAIN = "[-1, 1]"
GRADE_ROWS_DEG = ("[-90, -10)", "[-10, 10]", "(10, 90]")
GRADE_PRIORITIES = ("LS LS VR VR", "VR LS LS VR", "LS LS LS VR")
GRADE_LABELS = ("downgrade", "flat", "upgrade")
SLIP_ROWS = ("[-1, 0)", "[0, 0.2)", "[0.2, 0.5)", "[0.5, 0.8)", "[0.8, 1]")
SLIP_PRIORITIES = ("LS IM LS VR", "IM VR LS VR", "LS LS LS VR", "LS LS LS IM", "LS VR VR VR")
SLIP_LABELS = ("braking", "newly constructed", "dry asphalt", "snowy/wet", "icy")


def _parse_priorities(text: str) -> tuple[str, str, str, str]:
    return tuple(text.replace(",", " ").split())


def _table(name: str, domain: str, rows: Sequence[str], priorities: Sequence[str],
           labels: Sequence[str], convert: Callable[[float], float]) -> PolicyTable:
    if len(rows) != len(priorities):
        raise PolicyTableError(f"{name}: {len(rows)} row intervals but {len(priorities)} priority rows")
    labels = tuple(labels) if len(labels) == len(rows) else ("",) * len(rows)
    return PolicyTable(
        name=name,
        domain=Interval.parse(domain, convert),
        rows=tuple(PolicyRow(Interval.parse(r, convert), _parse_priorities(p), lab)
                   for r, p, lab in zip(rows, priorities, labels)),
    )


def grade_table(rows_deg: Sequence[str] = GRADE_ROWS_DEG, priorities: Sequence[str] = GRADE_PRIORITIES,
                labels: Sequence[str] = GRADE_LABELS) -> PolicyTable:
    """Table I with rows given in degrees; the table itself works in radians.

    The limits are converted with :func:`math.radians`, so ``theta = math.radians(10.0)`` hits the
    limit exactly.
    """
    return _table("Table I (grade)", GRADE_DOMAIN_DEG, rows_deg, priorities, labels, math.radians)


def slip_table(rows: Sequence[str] = SLIP_ROWS, priorities: Sequence[str] = SLIP_PRIORITIES,
               labels: Sequence[str] = SLIP_LABELS) -> PolicyTable:
    """Table II (slip ratio)."""
    return _table("Table II (slip)", SLIP_DOMAIN, rows, priorities, labels, float)


class AdaptiveWeights:
    """Eq 12: ``W = Ks W1(theta) + (1 - Ks) W2(s)``, normalised to sum 1.

    Parameters
    ----------
    grade : PolicyTable
        Table I, in radians.
    slip : PolicyTable
        Table II.
    scores : PriorityScores
        Numeric scores of LS, IM, VR.
    Ks : float
        Allocation coefficient in ``[0, 1]`` (the paper states ``0 < Ks < 1``; the end points
        are allowed to isolate one table).
    """

    def __init__(self, grade: PolicyTable, slip: PolicyTable, scores: PriorityScores = PriorityScores(),
                 Ks: float = 0.5):
        if not 0.0 <= Ks <= 1.0:
            raise ParameterError(f"Ks must be in [0, 1], got {Ks}")
        self.grade, self.slip, self.scores, self.Ks = grade, slip, scores, Ks
        self._grade_rows = [scores.row_weights(r.priorities) for r in grade.rows]
        self._slip_rows = [scores.row_weights(r.priorities) for r in slip.rows]
        # Every (grade row, slip row) pair, combined once: a step is then two look-ups.
        self._combined = [[self._mix(g, s) for s in self._slip_rows] for g in self._grade_rows]
        # The rows found last: checked first (the rows tile the domain without overlap, so a row
        # that contains the value is the one row_index would find).
        self._grade_intervals = [r.interval for r in grade.rows]
        self._slip_intervals = [r.interval for r in slip.rows]
        self._last_grade = self._last_slip = 0

    def _mix(self, w1: Sequence[float], w2: Sequence[float]) -> tuple[float, float, float, float]:
        k = self.Ks
        mixed = [k * a + (1.0 - k) * b for a, b in zip(w1, w2)]
        total = sum(mixed)
        return tuple(v / total for v in mixed)

    def sub_weights(self, theta: float, s: float):
        """``(W1(theta), W2(s))``: the normalised rows of Table I and Table II."""
        return self._grade_rows[self.grade.row_index(theta)], self._slip_rows[self.slip.row_index(s)]

    def weights(self, theta: float, s: float) -> tuple[float, float, float, float]:
        """``(W1, W2, W3, W4)`` for grade ``theta`` [rad] and slip ratio ``s`` [1]; sums to 1."""
        g = self._last_grade
        if not self._grade_intervals[g].contains(theta):
            g = self._last_grade = self.grade.row_index(theta)
        k = self._last_slip
        if not self._slip_intervals[k].contains(s):
            k = self._last_slip = self.slip.row_index(s)
        return self._combined[g][k]
