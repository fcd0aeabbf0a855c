"""Connections: one output drives one or more inputs, checked once before the run.

A connection ``from: plant.v`` -> ``to: mpc.v`` is valid when both ends exist, the source is an
output and the target an input, their types agree, their units agree (or the connection declares
a conversion) and no input is driven twice. :func:`check_connections` lists every violation at
once as :class:`ConnectionProblem` records, so the run-file validator can attach file and line.

Types agree when both ends have the same kind and the target can hold every value of the source:
Float32 and Float64 connect either way; an integer connects to an integer type whose range
contains the source's (Int8 -> Int32, UInt32 -> Int64, not Int64 -> Int8); an Enumeration to an
Enumeration of the same declared type (or either undeclared); Boolean, String and Binary to
their own type. Any other pair needs a declared conversion: ``convert: real`` (an integer,
Boolean or Enumeration as a number), ``convert: integer`` (a Real rounded to the nearest
integer, halves away from zero; an integer or Enumeration into another integer type; false /
true as 0 / 1) or ``convert: boolean`` (a number as ``value != 0``). Integer values are checked
against the target's range whenever they are set, so a declared narrowing that overflows stops
the run with a :class:`~cosim.errors.ValueRangeError`. Clock variables cannot be connected.

Unit conversion: ``target = scale * source + offset``. A connection may give ``scale``/``offset``
explicitly, or ``convert: auto`` to take them from the table of known linear conversions below
(between units that are both declared). A side with no declared unit (``""``) is not checked.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace

from cosim.errors import did_you_mean, with_article
from cosim.master.participant import Participant, Variable
from cosim.master.values import FMI_TYPES

# (from unit, to unit) -> scale; the reverse direction is derived.
_KNOWN_SCALES = {
    ("rad", "deg"): 180.0 / math.pi,
    ("rad/s", "deg/s"): 180.0 / math.pi,
    ("m/s", "km/h"): 3.6,
    ("m", "km"): 1e-3,
    ("m", "mm"): 1e3,
    ("s", "ms"): 1e3,
    ("rad/s", "rpm"): 60.0 / (2.0 * math.pi),
    ("1", "%"): 100.0,
}


def normalise_unit(unit: str) -> str:
    """Spelling-insensitive unit: ``m/s^2`` and ``m/s2`` compare equal."""
    return unit.replace("^", "").replace(" ", "")


def known_scale(from_unit: str, to_unit: str) -> float | None:
    """Scale of the known linear conversion ``from_unit -> to_unit``, or None."""
    a, b = normalise_unit(from_unit), normalise_unit(to_unit)
    if a == b:
        return 1.0
    if (a, b) in _KNOWN_SCALES:
        return _KNOWN_SCALES[(a, b)]
    if (b, a) in _KNOWN_SCALES:
        return 1.0 / _KNOWN_SCALES[(b, a)]
    return None


@dataclass(frozen=True)
class Endpoint:
    """``participant.variable``; the variable name may itself contain dots (FMI structured names)."""

    participant: str
    variable: str

    @classmethod
    def parse(cls, text: str, participants=None) -> Endpoint:
        """Split ``participant.variable``. A participant name may contain dots (the hierarchical
        names of an SSP's nested systems, ``sub.plant``): with ``participants`` given, the longest
        of them that ``text`` starts with (followed by a dot) is the participant."""
        participant, variable = split_signal(str(text), participants)
        if not participant or not variable:
            raise ValueError(f"'{text}' is not of the form participant.variable")
        return cls(participant, variable)

    def __str__(self) -> str:
        return f"{self.participant}.{self.variable}"


def split_signal(text: str, participants=None) -> tuple[str, str]:
    """``(participant, variable)`` of ``participant.variable`` (see :meth:`Endpoint.parse`)."""
    if participants:
        matches = [p for p in participants if text.startswith(p + ".") and len(text) > len(p) + 1]
        if matches:
            best = max(matches, key=len)
            return best, text[len(best) + 1:]
    participant, _, variable = text.partition(".")
    return participant, variable


@dataclass(frozen=True)
class Connection:
    """``target = scale * source + offset``; ``convert='auto'`` fills scale from the unit table."""

    source: Endpoint
    target: Endpoint
    scale: float = 1.0
    offset: float = 0.0
    convert: str | None = None  # auto (units) | real | integer | boolean (kinds)
    explicit: bool = False  # scale/offset were declared (even as 1 and 0): units are not compared
    cast: str | None = None  # resolved kind conversion: None | real | integer | boolean
    mapping: tuple = ()  # ((source value, target value), ...): values mapped, others passed on


@dataclass(frozen=True)
class ConnectionProblem:
    """A problem with connection number ``index``; ``field`` is ``from``, ``to`` or ``""``."""

    index: int
    field: str
    message: str


def _causality(causality: str) -> str:
    """``the independent variable``, ``a local variable``, ``a parameter``: what a variable is."""
    return {"independent": "the independent variable", "local": "a local variable"}.get(
        causality, with_article(causality))


def _endpoint_problem(participants: Mapping[str, Participant], end: Endpoint, want: str) -> str | None:
    participant = participants.get(end.participant)
    if participant is None:
        return f"no participant named '{end.participant}' (participants: {', '.join(participants)})"
    wanted = participant.outputs if want == "output" else participant.inputs
    if end.variable in wanted:
        return None
    other = participant.inputs if want == "output" else participant.outputs
    variables = getattr(participant, "variables", {})
    if end.variable in other or end.variable in variables:
        causality = "an input" if end.variable in participant.inputs else (
            "an output" if end.variable in participant.outputs else
            _causality(variables[end.variable].causality))
        return f"participant '{end.participant}': '{end.variable}' is {causality}, not an {want}"
    
    hint = did_you_mean(end.variable, list(wanted))
    return f"participant '{end.participant}' has no {want} '{end.variable}'{hint}"


_CASTS = {  # convert: -> (source kinds it accepts, target kinds it gives)
    "real": ({"Real", "Integer", "Boolean", "Enumeration"}, {"Real"}),
    "integer": ({"Real", "Integer", "Boolean", "Enumeration"}, {"Integer", "Enumeration"}),
    "boolean": ({"Real", "Integer", "Boolean", "Enumeration"}, {"Boolean"}),
}


def _range(variable: Variable) -> tuple[int, int] | None:
    t = FMI_TYPES.get(variable.fmi_type)
    return (t.low, t.high) if t is not None and t.low is not None else None


def type_problem(connection: Connection, source: Variable, target: Variable) -> tuple[str | None, str | None]:
    """(the cast the connection needs, a problem message or None) for ``source`` -> ``target``."""
    pair = f"{connection.source} is {source.fmi_type} but {connection.target} is {target.fmi_type}"
    if "Clock" in (source.type, target.type):
        return None, f"{pair}: Clock variables cannot be connected (cosim does not support clocks)"
    if connection.mapping:
        if source.type != target.type or source.type not in ("Boolean", "Integer", "Enumeration"):
            return None, f"a value mapping connects Boolean, Integer or Enumeration variables of one kind; {pair}"
        return None, None
    if connection.convert in _CASTS:
        sources, targets = _CASTS[connection.convert]
        if source.type not in sources or target.type not in targets:
            return None, (f"convert: {connection.convert} cannot connect them: {pair} (it takes "
                          f"{', '.join(sorted(sources))} to {' or '.join(sorted(targets))})")
        return connection.convert, None
    if connection.convert == "auto" and "Real" not in (source.type, target.type) or (
            connection.convert == "auto" and source.type != target.type):
        return None, f"convert: auto converts the units of Real values; {pair}"
    if source.type != target.type:
        hint = {"Real": "real", "Integer": "integer", "Enumeration": "integer", "Boolean": "boolean"}.get(target.type)
        more = f"; declare 'convert: {hint}' to convert" if hint and source.type in _CASTS[hint][0] else ""
        return None, f"type mismatch: {connection.source} is {source.type} but {connection.target} is {target.type}{more}"
    if source.type in ("Integer",) and source.fmi_type != target.fmi_type:
        src, tgt = _range(source), _range(target)
        if src and tgt and not (tgt[0] <= src[0] and src[1] <= tgt[1]):
            return None, (f"{pair}: not every {source.fmi_type} value fits {target.fmi_type}; declare "
                          f"'convert: integer' to connect them with a range check of every value")
    if source.type == "Enumeration" and source.declared_type and target.declared_type \
            and source.declared_type != target.declared_type:
        return None, (f"{pair} of different enumeration types ({source.declared_type}, {target.declared_type}); "
                      f"declare 'convert: integer' to connect their values")
    if source.type != "Real" and (connection.explicit or connection.scale != 1.0 or connection.offset != 0.0):
        return None, f"scale and offset apply to Real values; {connection.source} is {source.fmi_type}"
    return None, None


def resolve_conversion(connection: Connection, from_unit: str, to_unit: str) -> tuple[Connection, str | None]:
    """The connection with its scale set, and a problem message if the units disagree."""
    explicit = connection.explicit or connection.scale != 1.0 or connection.offset != 0.0
    if connection.convert == "auto":
        if not from_unit or not to_unit:
            return connection, "convert: auto needs declared units on both ends"
        scale = known_scale(from_unit, to_unit)
        if scale is None:
            return connection, f"no known conversion from [{from_unit}] to [{to_unit}]; give scale/offset"
        return Connection(connection.source, connection.target, scale, 0.0, "auto"), None
    if connection.convert in _CASTS:
        return connection, None
    if explicit or not from_unit or not to_unit:
        return connection, None
    if normalise_unit(from_unit) == normalise_unit(to_unit):
        return connection, None
    scale = known_scale(from_unit, to_unit)
    hint = f"; add 'convert: auto' (x {scale:g})" if scale is not None else "; declare scale/offset"
    return connection, (f"unit mismatch: {connection.source} is [{from_unit}] but "
                        f"{connection.target} expects [{to_unit}]{hint}")


def check_connections(participants: Mapping[str, Participant],
                      connections: Sequence[Connection]) -> tuple[list[Connection], list[ConnectionProblem]]:
    """Check all connections; returns them with resolved conversions, and every problem found."""
    problems: list[ConnectionProblem] = []
    resolved: list[Connection] = []
    drivers: dict[Endpoint, int] = {}
    for index, connection in enumerate(connections):
        bad = False
        for field, end, want in (("from", connection.source, "output"), ("to", connection.target, "input")):
            message = _endpoint_problem(participants, end, want)
            if message:
                problems.append(ConnectionProblem(index, field, message))
                bad = True
        if connection.target in drivers:
            problems.append(ConnectionProblem(index, "to", (
                f"input {connection.target} is already driven by connections[{drivers[connection.target]}]; "
                f"each input may have one driver")))
            bad = True
        else:
            drivers[connection.target] = index
        if bad:
            resolved.append(connection)
            continue
        source = participants[connection.source.participant].outputs[connection.source.variable]
        target = participants[connection.target.participant].inputs[connection.target.variable]
        cast, message = type_problem(connection, source, target)
        if message:
            problems.append(ConnectionProblem(index, "", message))
        fixed, message = resolve_conversion(connection, source.unit, target.unit) if source.type == "Real" \
            and target.type == "Real" else (connection, None)
        if message:
            problems.append(ConnectionProblem(index, "", message))
        resolved.append(replace(fixed, cast=cast))
    return resolved, problems
