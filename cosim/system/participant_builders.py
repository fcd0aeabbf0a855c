"""Build one participant from its description, with every problem reported on its key path.

FMUs (Co-Simulation, or Model Exchange when the run asks for it or the FMU offers nothing else),
controllers by registered name, and sources, whose signals take the type of the input they drive
(an Integer input driven from a CSV column holds exact integers).
"""

from __future__ import annotations

import math
import sys
from collections.abc import Mapping
from dataclasses import replace
from typing import Any

from cosim.description.run import ParticipantSpec, SignalSpec
from cosim.documents.reader import DocumentReader, join
from cosim.errors import FMUError, did_you_mean
from cosim.master.values import FMI_TYPES, shown
from cosim.participants.fmu import FMUParticipant
from cosim.participants.fmu_archive import FMUInfo, read_fmu_info
from cosim.participants.fmu_variables import not_an_item
from cosim.participants.sources import (
    HeldProfile,
    Profile,
    SourceParticipant,
    read_csv_profile,
    typed_values,
)
from cosim.participants.start_values import start_value_problems


def _profile(signal: SignalSpec, fmi_type: str, interpolation: str) -> Profile | HeldProfile:
    real = FMI_TYPES[fmi_type].kind == "Real"
    where = f"signal '{signal.name}'"
    if signal.profile == "constant":
        value = signal.value if signal.value is not None else 0.0
        if real:
            from cosim.participants.sources import constant

            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"{where}: a {fmi_type} signal needs a number, got {value!r}")
            if abs(value) > sys.float_info.max or not math.isfinite(value):  # (abs() first: a huge int)
                raise ValueError(f"{where}: a constant must be a finite number, got {shown(value)}")
            return constant(value)
        return HeldProfile((0.0,), typed_values([value], fmi_type, where))
    if signal.profile == "csv":
        return read_csv_profile(signal.file, signal.column, signal.time_column, interpolation, fmi_type)
    if real:
        return Profile(signal.times, signal.values, interpolation)
    return HeldProfile(signal.times, typed_values(signal.values, fmi_type, where))


def build_source(spec: ParticipantSpec, out: DocumentReader, driven: Mapping[str, Any],
                 items: Mapping[str, tuple[str, Mapping[str, int]]] | None = None) -> SourceParticipant | None:
    """``driven``: signal name -> the input :class:`Variable` it drives (its type and variability
    decide the signal's type and, for CSV, the interpolation: linear only for a continuous Real);
    ``items``: signal name -> (type, items) of the Enumeration it drives, whose values (or item
    names) it must hold."""
    profiles, units, descriptions, types = {}, {}, {}, {}
    for signal in spec.signals:
        target = driven.get(signal.name)
        fmi_type = signal.type or (target.fmi_type if target is not None else "Float64")
        continuous = target is None or target.variability == "continuous"
        interpolation = signal.interpolation or ("linear" if continuous and FMI_TYPES[fmi_type].kind == "Real"
                                                 else "step")
        enumeration = (items or {}).get(signal.name) if fmi_type == "Enumeration" else None
        try:
            if enumeration is not None:
                signal = _item_values(signal, enumeration[1])
            profile = _profile(signal, fmi_type, interpolation)
            if enumeration is not None:
                _check_items(profile, signal.name, *enumeration)
        except ValueError as exc:
            out.add(signal.path, str(exc))
            continue
        profiles[signal.name] = profile
        units[signal.name] = signal.unit
        descriptions[signal.name] = signal.description
        types[signal.name] = fmi_type
    if len(profiles) != len(spec.signals):
        return None
    return SourceParticipant(spec.name, profiles, units, descriptions, types)


def _item_values(signal: SignalSpec, items: Mapping[str, int]) -> SignalSpec:
    """``signal`` with the item names of an enumeration (``Fast``) replaced by their values."""
    def value(v):
        return items.get(v, v) if isinstance(v, str) else v

    return replace(signal, values=tuple(value(v) for v in signal.values), value=value(signal.value))


def _check_items(profile, name: str, enumeration: str, items: Mapping[str, int]) -> None:
    """ValueError naming the first value of ``profile`` that is no item of ``enumeration``."""
    for index, v in enumerate(profile.values):
        if v not in items.values():
            raise ValueError(not_an_item(f"signal '{name}': value {index + 1} = {v!r}", enumeration, items))


def build_fmu(spec: ParticipantSpec, out: DocumentReader, infos: dict[str, FMUInfo]):
    """An FMU participant, or None after reporting why it cannot be built."""
    try:
        info = read_fmu_info(spec.fmu)
    except FMUError as exc:
        out.add(join(spec.path, "fmu"), str(exc))
        return None
    infos[spec.name] = info
    for feature in info.unsupported:
        out.add(join(spec.path, "fmu"), f"{info.path.name}: not supported: {feature}")
    interface = spec.interface or ("co-simulation" if info.has_co_simulation else "model-exchange")
    if interface not in info.interfaces:
        names = {"co-simulation": "Co-Simulation", "model-exchange": "Model Exchange"}
        offered = " and ".join(names[i] for i in info.interfaces)
        out.add(join(spec.path, "interface") if spec.interface else join(spec.path, "fmu"),
                f"{info.path.name} has no {names[interface]} interface (it offers {offered})")
        return None
    bad = bool(info.unsupported)
    if interface in info.binary_problems:
        out.add(join(spec.path, "fmu"), f"{info.path.name}: {info.binary_problems[interface]}")
        bad = True
    problems = start_value_problems(info, spec.parameters)
    for name, message in problems.items():
        if message.startswith("no variable named"):
            settable = [v for v in info.variables.values() if v.causality in ("parameter", "input")]
            message = f"{info.path.name} has no variable '{name}'{_variable_hint(name, settable)}"
        else:
            message = f"{info.path.name}: {message}"
        out.add(join(join(spec.path, "parameters"), name), message)
    if bad:
        return None
    # With bad start values the participant is still built (without them), so that its
    # connections and recorded signals are checked too: every problem of the file at once.
    parameters = {k: v for k, v in spec.parameters.items() if k not in problems}
    if interface == "model-exchange":
        from cosim.participants.fmu_me import ModelExchangeParticipant

        cls = ModelExchangeParticipant
    else:
        cls = FMUParticipant
    try:
        return cls(spec.name, spec.fmu, parameters, logging_on=spec.logging, info=info, tolerance=spec.tolerance)
    except FMUError as exc:
        out.add(spec.path, str(exc))
        return None


def build_controller(spec: ParticipantSpec, out: DocumentReader):
    import controllers
    from controllers.base import ParameterError
    from cosim.participants.controller import ControllerParticipant

    try:
        registered = controllers.spec(spec.controller)
    except KeyError as exc:
        out.add(join(spec.path, "controller"), exc.args[0])
        return None
    parameters = dict(spec.parameters)
    config = None
    while config is None:  # report each bad parameter, then build without it (to check the rest)
        try:
            config = controllers.make_config(registered.config_cls, parameters)
        except ParameterError as exc:
            reported = _report_parameter_problems(exc.problems, spec, parameters, out)
            if not reported:
                return None
            for key in reported:
                del parameters[key]
        except (ValueError, TypeError) as exc:  # a user's config that raises errors of its own
            _report_parameter_problems([((), f"controller '{spec.controller}': {exc}")], spec, parameters, out)
            return None
    try:
        controller = registered.factory(config)
    except (ValueError, TypeError) as exc:
        out.add(join(spec.path, "parameters"), f"controller '{spec.controller}': {exc}")
        return None
    return ControllerParticipant(spec.name, controller, spec.controller)


def _report_parameter_problems(problems, spec: ParticipantSpec, parameters: Mapping[str, Any],
                               out: DocumentReader) -> set[str]:
    """Each (names, message) of a controller's parameter problems, at the key of a parameter it is
    about (of those given: one set by ``--set`` or a suite's ``set:`` first, so that the message
    says where the value came from); returns the parameters named, or an empty set when a problem
    names none of them (it is then reported at the ``parameters`` block)."""
    where = join(spec.path, "parameters")
    set_by = getattr(out, "set_by", {})
    named: set[str] = set()
    for names, message in problems:
        given = [n for n in names if n in parameters] or [n for n in [_named_parameter(message, parameters)] if n]
        if not given:
            out.add(where, message)
            return set()
        key = next((n for n in given if join(where, n) in set_by), given[0])
        out.add(join(where, key), message)
        named.update(given)
    return named


def _named_parameter(message: str, parameters: Mapping[str, Any]) -> str | None:
    """The parameter a controller's message is about: the first one it quotes (``unknown parameter
    'kpp' (did you mean 'kp'?)`` is about kpp, not kp)."""
    found = [(message.find(f"'{k}'"), k) for k in parameters if f"'{k}'" in message]
    if found:
        return min(found)[1]
    words = [w.strip(".,:;()") for w in message.replace("invalid", " ").split()]  # "ny must be ...", "eps_abs and ..."
    return next((w for w in words if w in parameters), None)


def _variable_hint(name: str, variables) -> str:
    """A did-you-mean by spelling, or else by meaning: the variable whose description has the
    word (``mass`` -> ``m``, "Vehicle mass")."""
    hint = did_you_mean(name, [v.name for v in variables])
    if hint:
        return hint
    import re

    word = re.compile(rf"\b{re.escape(name.replace('_', ' '))}\b", re.IGNORECASE)
    by_meaning = [v for v in variables if v.description and word.search(v.description)]
    if len(by_meaning) == 1:
        v = by_meaning[0]
        return f" (did you mean '{v.name}': {v.description}?)"
    return ""
