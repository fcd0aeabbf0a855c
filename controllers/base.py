"""The contract between a controller and whatever runs it.

Controllers are plain Python objects; they import neither fmpy nor cosim. The orchestrator wraps a
controller as a participant, calls :meth:`Controller.step` once per ``sample_period`` with the
latest values of its inputs, and publishes the returned outputs. All signals are real numbers in
the SI units declared on their :class:`Signal` (integer-valued telemetry such as a solver status
is returned as a float holding an integer).

Parameters are the fields of a frozen dataclass (the controller's ``Config``); a run file's
``parameters:`` block and the CLI's ``--set`` fill them through :func:`make_config`, which rejects
unknown names, values of the wrong type and values outside the field's range
(:mod:`controllers.ranges`: declared per field; a float field without one takes finite numbers).
"""

from __future__ import annotations

import dataclasses
import difflib
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

from controllers.ranges import field_ranges, shown, value_problem


@dataclass(frozen=True)
class Signal:
    """A controller input or output: name, SI unit (``"1"`` for dimensionless) and meaning."""

    name: str
    unit: str = "1"
    description: str = ""
    start: float = 0.0


@runtime_checkable
class Controller(Protocol):
    """A sampled controller.

    Call order: ``reset()`` once before the first step (and again to restart), then ``step(t,
    inputs)`` every ``sample_period`` seconds, with ``t`` the sample time [s] and ``inputs`` a
    mapping that holds a value for every declared input.
    """

    inputs: tuple[Signal, ...]
    outputs: tuple[Signal, ...]
    sample_period: float

    def reset(self) -> None: ...

    def step(self, t: float, inputs: Mapping[str, float]) -> dict[str, float]: ...


def did_you_mean(name: str, choices) -> str:
    """`` (did you mean 'x'?)`` for the closest of ``choices`` to ``name``, or ``""``."""
    close = difflib.get_close_matches(str(name), [str(c) for c in choices], n=1)
    return f" (did you mean '{close[0]}'?)" if close else ""


class ParameterError(ValueError):
    """A controller parameter is unknown or has a value of the wrong type or range.

    ``names``: the parameters the message is about (a bound on one, or two that contradict each
    other), so that a caller can say where each was set; ``problems``: (names, message) of each
    problem when the message reports several (one pair, ``names`` and the message, otherwise).
    """

    def __init__(self, message: str, names: tuple[str, ...] = (),
                 problems: tuple[tuple[tuple[str, ...], str], ...] | None = None):
        super().__init__(message)
        self.names = tuple(names)
        self.problems = tuple(problems) if problems is not None else ((self.names, message),)


def several_problems(problems: list[tuple[tuple[str, ...], str]], prefix: str = "") -> ParameterError:
    """One ParameterError for ``problems`` ((names, message) each): the messages joined by ``; ``."""
    names = tuple(dict.fromkeys(name for group, _ in problems for name in group))
    return ParameterError(prefix + "; ".join(message for _, message in problems), names, tuple(problems))


def _field_types(config_cls: type) -> dict[str, Any]:
    hints = typing.get_type_hints(config_cls)
    return {f.name: hints[f.name] for f in dataclasses.fields(config_cls)}


def _coerce(name: str, value: Any, annotation: Any) -> Any:
    """Convert ``value`` to the declared type of parameter ``name`` or raise ParameterError."""
    origin = typing.get_origin(annotation)
    if origin in (typing.Union, types.UnionType):
        options = [a for a in typing.get_args(annotation) if a is not type(None)]
        if value is None:
            return None
        errors = []
        for option in options:
            try:
                return _coerce(name, value, option)
            except ParameterError as exc:
                errors.append(str(exc))
        raise ParameterError(errors[0])
    if origin is typing.Literal:
        allowed = typing.get_args(annotation)
        if value not in allowed:
            raise ParameterError(f"parameter '{name}' must be one of {list(allowed)}, got {shown(value)}")
        return value
    if origin in (tuple, list):
        if not isinstance(value, (list, tuple)):
            raise ParameterError(f"parameter '{name}' must be a list, got {shown(value)}")
        args = typing.get_args(annotation)
        item = args[0] if args else Any
        return tuple(_coerce(f"{name}[{i}]", v, item) for i, v in enumerate(value))
    if annotation is bool:
        if not isinstance(value, bool):
            raise ParameterError(f"parameter '{name}' must be true or false, got {shown(value)}")
        return value
    if annotation is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ParameterError(f"parameter '{name}' must be an integer, got {shown(value)}")
        return value
    if annotation is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParameterError(f"parameter '{name}' must be a number, got {shown(value)}")
        try:
            return float(value)
        except OverflowError:
            raise ParameterError(f"parameter '{name}' = {shown(value)} is too large for a number (a double "
                                 f"holds at most about 1.8e308)") from None
    if annotation is str:
        if not isinstance(value, str):
            raise ParameterError(f"parameter '{name}' must be a string, got {shown(value)}")
        return value
    return value


def range_problems(config) -> list[tuple[str, str]]:
    """(field, message) for every field of the dataclass ``config`` whose value lies outside its
    declared range (:mod:`controllers.ranges`)."""
    found = []
    for name, allowed in field_ranges(type(config)).items():
        problem = value_problem(name, getattr(config, name), allowed)
        if problem:
            found.append((name, problem))
    return found


def check_ranges(config) -> None:
    """ParameterError naming the first field of the dataclass ``config`` whose value lies outside
    its declared range; the configs call it first in ``__post_init__``."""
    for name, problem in range_problems(config)[:1]:
        raise ParameterError(problem, (name,))


def make_config(config_cls: type, values: Mapping[str, Any]):
    """Build a frozen config dataclass from a mapping, checking names, types and ranges.

    Unknown names raise :class:`ParameterError` with a did-you-mean suggestion, a renamed one
    (the class's ``RENAMED``: old name -> (new name, why)) names its new name; values are
    converted to the declared field type (int -> float is allowed, bool is never a number) and
    must lie in the field's range (a float field without a declared one: any finite number): every
    value outside is reported (:attr:`ParameterError.problems`) before the config's own checks of
    how its fields fit together run.
    """
    types_ = _field_types(config_cls)
    ranges = field_ranges(config_cls)
    renamed = getattr(config_cls, "RENAMED", {})
    kwargs, outside = {}, []
    for name, value in values.items():
        if name in renamed:
            raise ParameterError(f"parameter '{name}' is now '{renamed[name][0]}' ({renamed[name][1]})", (name,))
        if name not in types_:
            hint = did_you_mean(name, list(types_))
            raise ParameterError(f"unknown parameter '{name}'{hint}; known: {', '.join(types_)}", (name,))
        try:
            kwargs[name] = _coerce(name, value, types_[name])
        except ParameterError as exc:
            raise ParameterError(str(exc), (name,)) from None
        problem = value_problem(name, kwargs[name], ranges[name]) if name in ranges else None
        if problem:
            outside.append(((name,), problem))
    if outside:
        raise several_problems(outside)
    return config_cls(**kwargs)
