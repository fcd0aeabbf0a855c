"""The contract between a controller and whatever runs it.

Controllers are plain Python objects; they import neither fmpy nor cosim. The orchestrator wraps a
controller as a participant, calls :meth:`Controller.step` once per ``sample_period`` with the
latest values of its inputs, and publishes the returned outputs. All signals are real numbers in
the SI units declared on their :class:`Signal` (integer-valued telemetry such as a solver status
is returned as a float holding an integer).

Parameters are the fields of a frozen dataclass (the controller's ``Config``); a run file's
``parameters:`` block and the CLI's ``--set`` fill them through :func:`make_config`, which rejects
unknown names and values of the wrong type.
"""

from __future__ import annotations

import dataclasses
import difflib
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable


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
    """A controller parameter is unknown or has a value of the wrong type or range."""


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
            raise ParameterError(f"parameter '{name}' must be one of {list(allowed)}, got {value!r}")
        return value
    if origin in (tuple, list):
        if not isinstance(value, (list, tuple)):
            raise ParameterError(f"parameter '{name}' must be a list, got {value!r}")
        args = typing.get_args(annotation)
        item = args[0] if args else Any
        return tuple(_coerce(f"{name}[{i}]", v, item) for i, v in enumerate(value))
    if annotation is bool:
        if not isinstance(value, bool):
            raise ParameterError(f"parameter '{name}' must be true or false, got {value!r}")
        return value
    if annotation is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ParameterError(f"parameter '{name}' must be an integer, got {value!r}")
        return value
    if annotation is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParameterError(f"parameter '{name}' must be a number, got {value!r}")
        return float(value)
    if annotation is str:
        if not isinstance(value, str):
            raise ParameterError(f"parameter '{name}' must be a string, got {value!r}")
        return value
    return value


def make_config(config_cls: type, values: Mapping[str, Any]):
    """Build a frozen config dataclass from a mapping, checking names and types.

    Unknown names raise :class:`ParameterError` with a did-you-mean suggestion, a renamed one
    (the class's ``RENAMED``: old name -> (new name, why)) names its new name; values are
    converted to the declared field type (int -> float is allowed, bool is never a number).
    """
    types_ = _field_types(config_cls)
    renamed = getattr(config_cls, "RENAMED", {})
    kwargs = {}
    for name, value in values.items():
        if name in renamed:
            raise ParameterError(f"parameter '{name}' is now '{renamed[name][0]}' ({renamed[name][1]})")
        if name not in types_:
            hint = did_you_mean(name, list(types_))
            raise ParameterError(f"unknown parameter '{name}'{hint}; known: {', '.join(types_)}")
        kwargs[name] = _coerce(name, value, types_[name])
    return config_cls(**kwargs)
