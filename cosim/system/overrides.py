"""Overrides of a run description: ``--set participant.parameter=value`` and suites' ``set:``.

An override replaces an FMU's start value or a controller's parameter; on a source it replaces
the named signal by a constant. The values are read as a run file reads them (YAML 1.2 scalars).
"""

from __future__ import annotations

import sys
from collections.abc import Mapping
from dataclasses import replace
from typing import Any

from cosim.description.run import ParticipantSpec, RunSpec, SignalSpec
from cosim.documents.loader import parse_set_value
from cosim.errors import ConfigError, Problem, did_you_mean
from cosim.master.connections import split_signal
from cosim.master.values import shown


def parse_override(text: str) -> tuple[str, str, Any]:
    """``participant.param=value`` -> (participant, param, value); the value as a run file reads
    it (:func:`cosim.documents.loader.parse_set_value`)."""
    key, eq, raw = text.partition("=")
    participant, dot, parameter = key.strip().partition(".")
    if not eq or not dot or not participant or not parameter:
        raise ValueError(f"{shown(text)}: expected participant.parameter=value")
    return participant, parameter, parse_set_value(raw, f"{participant}.{parameter}")


def _override_source(spec: ParticipantSpec, values: Mapping[str, Any], problems: list[Problem],
                     source: str = "--set") -> ParticipantSpec:
    """A source with the named signals replaced by constants (``--set road.v_ref=15``)."""
    signals = {s.name: s for s in spec.signals}
    for name, value in values.items():
        if name not in signals:
            hint = did_you_mean(name, list(signals))
            problems.append(Problem(source, None, f"{spec.name}.{name}", f"source '{spec.name}' has no signal '{name}'{hint}"))
        elif isinstance(value, (dict, list)) or value is None:
            problems.append(Problem(source, None, f"{spec.name}.{name}",
                                    f"a source signal can be set to a constant value, not {value!r}"))
        else:
            old = signals[name]
            numeric = (isinstance(value, (int, float)) and not isinstance(value, bool)
                       and abs(value) <= sys.float_info.max)  # (a larger int is refused as it is)
            signals[name] = SignalSpec(old.name, old.path, "constant", value=float(value) if numeric and old.type
                                       in (None, "Float64", "Float32") else value, unit=old.unit,
                                       description=old.description, type=old.type)
    return replace(spec, signals=tuple(signals.values()))


def _regrouped(overrides: Mapping[str, Mapping[str, Any]], names: list[str]) -> dict[str, dict[str, Any]]:
    """``{"sub": {"plant.m": 1}}`` as ``{"sub.plant": {"m": 1}}`` when ``sub.plant`` is a
    participant (the hierarchical names of an SSP's nested systems)."""
    result: dict[str, dict[str, Any]] = {}
    for participant, values in overrides.items():
        for key, value in values.items():
            name, variable = split_signal(f"{participant}.{key}", names)
            if name not in names:
                name, variable = participant, key
            result.setdefault(name, {})[variable] = value
    return result


def apply_overrides(spec: RunSpec, overrides: Mapping[str, Mapping[str, Any]], source: str = "--set") -> RunSpec:
    """A copy of ``spec`` with parameters replaced; unknown participants are a ConfigError.

    For an FMU or a controller the values replace parameters (and FMU start values); for a
    source, a signal name set to a number replaces that signal by a constant. ``source`` names
    where the values come from (``--set``, a suite's ``set:``): a problem with one of them is
    reported as ``--set plant.m: ...``, not at a line of the run file (``spec.set_by``).
    """
    names = [p.name for p in spec.participants]
    overrides = _regrouped(overrides, names)
    problems = []
    for name in overrides:
        if name not in names:
            hint = did_you_mean(name, names)
            problems.append(Problem(source, None, name, f"no participant named '{name}'{hint}"))
    set_by = dict(spec.set_by)
    for p in spec.participants:
        signals = {s.name: s.path for s in p.signals}  # a source's: the problems of a signal are at its path
        for key in overrides.get(p.name, {}):
            set_by[signals.get(key, f"{p.path}.parameters.{key}")] = f"{source} {p.name}.{key}"
    participants = []
    for p in spec.participants:
        if p.name not in overrides:
            participants.append(p)
        elif p.kind == "source":
            participants.append(_override_source(p, overrides[p.name], problems, source))
        else:
            participants.append(replace(p, parameters={**p.parameters, **overrides[p.name]}))
    if problems:
        raise ConfigError(problems)
    return replace(spec, participants=tuple(participants), set_by=set_by)
