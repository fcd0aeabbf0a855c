"""Pass/fail criteria over recorded signals: a small expression language, parsed, never eval'd.

Grammar (whitespace-insensitive)::

    criterion  := aggregate  ('<' | '<=' | '>' | '>=')  number
    aggregate  := NAME '(' signal (',' argument)* ')'          # from the vocabulary below
    argument   := number | NAME '=' number
    signal     := term (('+' | '-') term)*
    term       := factor (('*' | '/') factor)*
    factor     := number | SIGNAL | 'abs' '(' signal ')' | '(' signal ')' | '-' factor
    SIGNAL     := participant.variable, or a bare variable name if it is unique in the run

Parentheses, ``abs(...)`` and unary minus signs nest at most :data:`MAX_NESTING` levels deep, and
a criterion is at most :data:`MAX_LENGTH` characters long (beyond either: a CriterionError naming
the bound, never a RecursionError); a chain of terms (``a + b - c ...``, ``a * b / c ...``) is
read and evaluated in one pass, left to right, in time linear in its length.

Vocabulary (every aggregate reduces a signal over the evaluation window to one number):

============================  ============================================================
``max(x)``, ``min(x)``        largest / smallest value
``rms(x)``, ``mean(x)``       root mean square / mean over the samples
``final(x)``                  the last value
``settling_time(x, target=, band=)``  time [s] from the window start after which
                              ``|x - target| <= band`` holds to the end (inf if it never does)
``overshoot(x, target=)``     largest excursion past ``target`` in the direction of travel
                              from the window's first value (0 if none), in x's units
``time_above(x, bound=)``     total time [s] with ``x > bound``
``min_clearance(x)``          smallest value of a clearance signal (``min`` by another name)
============================  ============================================================

Each criterion may restrict its window with ``after`` / ``before`` [s] (in the suite file). The
window holds the recorded rows with ``after <= time <= before``; or with ``last`` [s], the rows of
the run's final ``last`` seconds (``time >= t_end - last``, ``t_end`` the last recorded time: the
same criterion for runs of different lengths). Aggregates over time use the sample spacing of
the recording.
"""

from __future__ import annotations

import math
import operator
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from cosim.report.signals import overshoot_of, settling_time_of, time_above

MAX_NESTING = 50  # levels of parentheses, abs() and unary minus signs in one criterion
MAX_LENGTH = 100_000  # characters of one criterion
_SHOWN = 80  # characters of a long criterion quoted in a message

_COMPARISONS = {"<": operator.lt, "<=": operator.le, ">": operator.gt, ">=": operator.ge}
_TOKEN = re.compile(r"\s*(?:(?P<number>\d+(?:\.\d*)?(?:[eE][-+]?\d+)?|\.\d+(?:[eE][-+]?\d+)?)"
                    r"|(?P<name>[A-Za-z_][A-Za-z0-9_]*(?:\.[A-Za-z_][A-Za-z0-9_.\[\]]*)?)"
                    r"|(?P<op><=|>=|[-+*/(),<>=])|(?P<bad>\S))")


class CriterionError(ValueError):
    """A criterion that cannot be parsed or evaluated; the message points at the problem."""


# -- syntax tree -----------------------------------------------------------------------------


@dataclass(frozen=True)
class Number:
    value: float


@dataclass(frozen=True)
class SignalRef:
    name: str


@dataclass(frozen=True)
class Unary:
    op: str  # "-" or "abs"
    operand: object


@dataclass(frozen=True)
class Chain:
    """``first op operand op operand ...`` of one precedence level (``+ -`` or ``* /``),
    evaluated left to right: a flat tree however long the chain."""

    first: object
    rest: tuple[tuple[str, object], ...]


@dataclass(frozen=True)
class Aggregate:
    function: str
    signal: object
    args: tuple[float, ...] = ()
    kwargs: tuple[tuple[str, float], ...] = ()


@dataclass(frozen=True)
class Criterion:
    """A parsed criterion ``aggregate op bound`` with its window and display name."""

    text: str
    aggregate: Aggregate
    op: str
    bound: float
    name: str = ""
    after: float | None = None
    before: float | None = None
    signals: tuple[str, ...] = field(default=())
    last: float | None = None
    only: tuple[tuple[str, tuple[str, ...]], ...] = ()  # (axis, labels): the runs it applies to

    def label(self) -> str:
        return self.name or self.text

    def applies_to(self, axes: Sequence[tuple[str, str]]) -> bool:
        """Whether a run with these ``(axis, label)`` values is judged by this criterion."""
        values = dict(axes)
        return all(values.get(axis) in labels for axis, labels in self.only)


# -- vocabulary ------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Function:
    parameters: tuple[str, ...]  # extra parameters after the signal, in positional order
    required: tuple[str, ...] = ()


VOCABULARY: dict[str, _Function] = {
    "max": _Function(()), "min": _Function(()), "rms": _Function(()), "mean": _Function(()),
    "final": _Function(()), "min_clearance": _Function(()),
    "settling_time": _Function(("target", "band"), ("target", "band")),
    "overshoot": _Function(("target",), ("target",)),
    "time_above": _Function(("bound",), ("bound",)),
}


# -- parser ----------------------------------------------------------------------------------


def shown(text: str) -> str:
    """A criterion as messages quote it: whole, or its start and end when it is long."""
    return text if len(text) <= _SHOWN else f"{text[:_SHOWN - 20]} ... {text[-15:]}"


class _Parser:
    def __init__(self, text: str):
        self.text = text
        self.shown = shown(text)
        if len(text) > MAX_LENGTH:
            raise CriterionError(f"'{self.shown}' is {len(text):,} characters long, more than the {MAX_LENGTH:,} a "
                                 f"criterion may have")
        self.tokens: list[tuple[str, str, int]] = [
            (m.lastgroup, m.group(m.lastgroup), m.start(m.lastgroup)) for m in _TOKEN.finditer(text)]
        bad = next((t for t in self.tokens if t[0] == "bad"), None)
        if bad is not None:
            raise CriterionError(f"unexpected character {bad[1]!r} at position {bad[2] + 1} in '{self.shown}'")
        self.index = 0
        self.depth = 0  # parentheses, abs() and unary minus signs open at the current token

    def _peek(self) -> tuple[str, str, int] | None:
        return self.tokens[self.index] if self.index < len(self.tokens) else None

    def _fail(self, expected: str):
        token = self._peek()
        where = f"'{token[1]}' at position {token[2] + 1}" if token else "the end"
        raise CriterionError(f"expected {expected} but found {where} in '{self.shown}'")

    def _take(self, value: str | None = None, kind: str | None = None) -> str:
        token = self._peek()
        if token is None or (value is not None and token[1] != value) or (kind is not None and token[0] != kind):
            self._fail(f"'{value}'" if value else kind or "a token")
        self.index += 1
        return token[1]

    def _accept(self, value: str) -> bool:
        token = self._peek()
        if token is not None and token[0] == "op" and token[1] == value:
            self.index += 1
            return True
        return False

    def criterion(self) -> tuple[Aggregate, str, float]:
        aggregate = self.aggregate()
        token = self._peek()
        if token is None or token[1] not in _COMPARISONS:
            self._fail("a comparison (<, <=, >, >=)")
        self.index += 1
        bound = self.number()
        if self._peek() is not None:
            self._fail("the end of the criterion")
        return aggregate, token[1], bound

    def number(self) -> float:
        sign = -1.0 if self._accept("-") else 1.0
        return sign * float(self._take(kind="number"))

    def aggregate(self) -> Aggregate:
        token = self._peek()
        if token is None or token[0] != "name" or token[1] not in VOCABULARY:
            known = ", ".join(VOCABULARY)
            found = f"'{token[1]}'" if token else "nothing"
            raise CriterionError(f"a criterion starts with one of {known}; found {found} in '{self.shown}'")
        name = self._take(kind="name")
        spec = VOCABULARY[name]
        self._take("(")
        signal = self.signal()
        args: list[float] = []
        kwargs: dict[str, float] = {}
        while self._accept(","):
            token = self._peek()
            following = self.tokens[self.index + 1] if self.index + 1 < len(self.tokens) else None
            if token and token[0] == "name" and following and following[1] == "=":
                key = self._take(kind="name")
                self._take("=")
                if key not in spec.parameters:
                    raise CriterionError(f"{name}() has no parameter '{key}' (parameters: "
                                         f"{', '.join(spec.parameters) or 'none'}) in '{self.shown}'")
                if key in kwargs:
                    raise CriterionError(f"{name}(): '{key}' given twice in '{self.shown}'")
                kwargs[key] = self.number()
            else:
                args.append(self.number())
        self._take(")")
        if len(args) > len(spec.parameters):
            raise CriterionError(f"{name}() takes at most {len(spec.parameters)} number(s) after the "
                                 f"signal in '{self.shown}'")
        for key, value in zip(spec.parameters, args):
            if key in kwargs:
                raise CriterionError(f"{name}(): '{key}' given twice in '{self.shown}'")
            kwargs[key] = value
        missing = [p for p in spec.required if p not in kwargs]
        if missing:
            raise CriterionError(f"{name}() needs {', '.join(missing)} in '{self.shown}'")
        return Aggregate(name, signal, (), tuple(sorted(kwargs.items())))

    def signal(self):
        return self._chain(self.term, ("+", "-"))

    def term(self):
        return self._chain(self.factor, ("*", "/"))

    def _chain(self, operand, operators: tuple[str, str]):
        first, rest = operand(), []
        while (token := self._peek()) is not None and token[0] == "op" and token[1] in operators:
            self.index += 1
            rest.append((token[1], operand()))
        return Chain(first, tuple(rest)) if rest else first

    def _nested(self, read):
        """``read()`` one level deeper (a parenthesis, abs() or a unary minus): CriterionError
        past :data:`MAX_NESTING` levels."""
        self.depth += 1
        if self.depth > MAX_NESTING:
            token = self._peek()
            where = f" at position {token[2] + 1}" if token else ""
            raise CriterionError(f"'{self.shown}' nests deeper than {MAX_NESTING} levels of parentheses, abs() and "
                                 f"unary minus signs{where}: write it with fewer levels")
        try:
            return read()
        finally:
            self.depth -= 1

    def factor(self):
        token = self._peek()
        if token is None:
            self._fail("a signal, a number or '('")
        kind, value, _ = token
        if kind == "number":
            self.index += 1
            return Number(float(value))
        if value == "-":
            self.index += 1
            return Unary("-", self._nested(self.factor))
        if value == "(":
            self.index += 1
            node = self._nested(self.signal)
            self._take(")")
            return node
        if kind == "name" and value == "abs":
            self.index += 1
            self._take("(")
            node = self._nested(self.signal)
            self._take(")")
            return Unary("abs", node)
        if kind == "name":
            if value in VOCABULARY:
                raise CriterionError(f"aggregates cannot be nested: '{value}' inside another in '{self.shown}'")
            self.index += 1
            return SignalRef(value)
        self._fail("a signal, a number or '('")


def _signals_of(node) -> list[str]:
    """The signal names of an expression, in order (with repeats)."""
    if isinstance(node, SignalRef):
        return [node.name]
    if isinstance(node, Unary):
        return _signals_of(node.operand)
    if isinstance(node, Chain):
        names = _signals_of(node.first)
        for _, operand in node.rest:
            names.extend(_signals_of(operand))
        return names
    return []


def parse_criterion(text: str, name: str = "", after: float | None = None,
                    before: float | None = None, last: float | None = None) -> Criterion:
    """Parse ``text``; CriterionError naming what was expected and where."""
    aggregate, op, bound = _Parser(str(text)).criterion()
    signals = tuple(dict.fromkeys(_signals_of(aggregate.signal)))
    if not signals:
        raise CriterionError(f"'{shown(str(text))}' refers to no recorded signal: it would decide the same for every run")
    if after is not None and before is not None and before <= after:
        raise CriterionError(f"the window of '{shown(str(text))}' is empty: before = {before} <= after = {after}")
    if last is not None and (after is not None or before is not None):
        raise CriterionError(f"the window of '{shown(str(text))}' is given twice: 'last' or 'after'/'before', not both")
    if last is not None and not (math.isfinite(last) and last > 0):
        raise CriterionError(f"the window of '{shown(str(text))}' is empty: last = {last} s, expected a duration > 0")
    return Criterion(str(text), aggregate, op, bound, name, after, before, signals, last)


def resolve_signal(name: str, columns: Sequence[str]) -> str:
    """The column a signal name refers to: exact, or a unique ``*.name`` suffix match."""
    if name in columns:
        return name
    matches = [c for c in columns if c.split(".", 1)[-1] == name]
    if len(matches) == 1:
        return matches[0]
    if not matches:
        raise CriterionError(f"no recorded signal '{name}' (recorded: {', '.join(c for c in columns if c != 'time')})")
    raise CriterionError(f"signal '{name}' is ambiguous: {', '.join(matches)}; write participant.variable")


def check_signals(criterion: Criterion, columns: Sequence[str]) -> None:
    """Raise CriterionError if a signal of ``criterion`` is not among ``columns``."""
    for name in criterion.signals:
        resolve_signal(name, columns)


# -- evaluation ------------------------------------------------------------------------------


def evaluate_signal(node, data: Mapping[str, np.ndarray], columns: Sequence[str]) -> np.ndarray:
    """The signal expression ``node`` (an aggregate's argument) on the samples of ``data``."""
    if isinstance(node, Number):
        return np.asarray(node.value)
    if isinstance(node, SignalRef):
        return data[resolve_signal(node.name, columns)]
    if isinstance(node, Unary):
        value = evaluate_signal(node.operand, data, columns)
        return np.abs(value) if node.op == "abs" else -value
    value = evaluate_signal(node.first, data, columns)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        for op, operand in node.rest:
            value = _OPERATORS[op](value, evaluate_signal(operand, data, columns))
    return value


_OPERATORS = {"+": np.add, "-": np.subtract, "*": np.multiply, "/": np.true_divide}


def evaluate_aggregate(aggregate: Aggregate, t: np.ndarray, data: Mapping[str, np.ndarray],
                       columns: Sequence[str]) -> float:
    """The aggregate's value over samples ``t`` (the window) of ``data``."""
    x = np.broadcast_to(evaluate_signal(aggregate.signal, data, columns), t.shape).astype(float)
    if x.size == 0:
        raise CriterionError("the evaluation window holds no samples")
    if not np.isfinite(x).all():
        return math.nan  # a NaN or inf sample: the criterion cannot hold (the verdict fails)
    kw = dict(aggregate.kwargs)
    f = aggregate.function
    if f in ("max",):
        return float(np.max(x))
    if f in ("min", "min_clearance"):
        return float(np.min(x))
    if f == "rms":
        return float(np.sqrt(np.mean(x**2)))
    if f == "mean":
        return float(np.mean(x))
    if f == "final":
        return float(x[-1])
    if f == "settling_time":
        return settling_time_of(t, x, kw["target"], kw["band"])
    if f == "overshoot":
        return overshoot_of(x, kw["target"])
    if f == "time_above":
        return time_above(t, x, kw["bound"])
    raise CriterionError(f"unknown aggregate {f}")  # pragma: no cover - the parser rejects it


@dataclass(frozen=True)
class Outcome:
    """A criterion evaluated on one run: ``passed`` and the measured ``value``."""

    criterion: Criterion
    value: float
    passed: bool

    def message(self) -> str:
        c = self.criterion
        window = ""
        if c.after is not None or c.before is not None:
            window = f" for t in [{c.after if c.after is not None else '-inf'}, {c.before if c.before is not None else 'inf'}] s"
        elif c.last is not None:
            window = f" over the last {c.last:g} s"
        verdict = "holds" if self.passed else "violated"
        return f"{c.aggregate.function}(...) = {self.value:.6g}, required {c.op} {c.bound:g}{window}: {verdict}"


def evaluate(criterion: Criterion, frame) -> Outcome:
    """Evaluate ``criterion`` on a results DataFrame (``time`` plus signal columns)."""
    t = frame["time"].to_numpy(dtype=float)
    mask = np.ones(t.shape, dtype=bool)
    if criterion.after is not None:
        mask &= t >= criterion.after - 1e-9
    if criterion.before is not None:
        mask &= t <= criterion.before + 1e-9
    if criterion.last is not None and t.size:
        mask &= t >= t[-1] - criterion.last - 1e-9
    columns = list(frame.columns)
    needed = {resolve_signal(n, columns) for n in criterion.signals}
    data = {c: frame[c].to_numpy(dtype=float)[mask] for c in needed}
    value = evaluate_aggregate(criterion.aggregate, t[mask], data, columns)
    passed = bool(_COMPARISONS[criterion.op](value, criterion.bound)) and not math.isnan(value)
    return Outcome(criterion, value, passed)
