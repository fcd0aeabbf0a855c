"""An SSP as a run description: ``cosim run SYSTEM.ssp`` and the ``ssp:`` participants of run files.

Each ``ssd:Component`` (of any nesting level) becomes an FMU participant (Model Exchange where
its ``implementation`` says so), each resolved connection a connection; the top-level system's
inputs become a source participant named after the system, its outputs recorded aliases; the
default experiment gives the time grid. Missing DefaultExperiment values are taken from the FMUs'
default experiments (the smallest stepSize, the latest stopTime) and noted in run.json. Nothing
is built here (:mod:`cosim.system` does that).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from cosim.description.run import ParticipantSpec, RunSpec, SignalSpec, TimeSpec
from cosim.errors import ConfigError, Problem
from cosim.ssp.document import ImportedSystem
from cosim.ssp.ssd import read_ssp

_SOURCE_TYPES = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String",
                 "Enumeration": "Int32"}


def _participants(system: ImportedSystem, group_path: str) -> list[ParticipantSpec]:
    result = []
    for component in system.components.values():
        result.append(ParticipantSpec(
            name=component.participant, path=f"{group_path}{component.path}", kind="fmu", fmu=component.fmu,
            parameters=dict(component.parameters), step=component.step, interface=component.interface))
    if system.inputs:
        signals = []
        for name, (connector, value) in system.inputs.items():
            fmi_type = _SOURCE_TYPES.get(connector.type or "Real", "Float64")
            default = {"Float64": 0.0, "Int32": 0, "Boolean": False, "String": ""}[fmi_type]
            signals.append(SignalSpec(name, f"{group_path}System/Connector[{name}]", "constant",
                                      value=default if value is None else value, unit=connector.unit or "",
                                      description=f"input '{name}' of system '{system.name}'", type=fmi_type))
            if value is None:
                system.notes.append(f"input '{name}' of the top-level system has no parameter binding: it holds "
                                    f"{default!r}")
        result.append(ParticipantSpec(name=system.source_participant, path=f"{group_path}System", kind="source",
                                      signals=tuple(signals)))
    return result


def _experiment_from_fmus(system: ImportedSystem, step, stop):
    """The DefaultExperiment values the SSD does not give, from the FMUs' default experiments."""
    infos = [c.info for c in system.components.values() if c.info is not None]
    if step is None:
        steps = [i.default_step for i in infos if i.default_step]
        if steps:
            step = min(steps)
            system.notes.append(f"communication step {step:g} s: the smallest DefaultExperiment stepSize of the "
                                f"FMUs (the SSD gives none)")
    if stop is None:
        stops = [i.default_stop for i in infos if i.default_stop is not None]
        if stops:
            stop = max(stops)
            system.notes.append(f"stop time {stop:g} s: the latest DefaultExperiment stopTime of the FMUs (the SSD "
                                f"gives none)")
    return step, stop


def load_ssp_run(ssp: Path | str, step: float | None = None, stop: float | None = None,
                 algorithm: str | None = None, start: float | None = None) -> RunSpec:
    """A :class:`RunSpec` for ``cosim run SYSTEM.ssp`` (or an unpacked folder, or a bare .ssd);
    ConfigError listing every problem."""
    ssp = Path(ssp)
    system = read_ssp(ssp)
    problems = list(system.problems)
    step = step if step is not None else system.step
    stop = stop if stop is not None else system.stop
    step, stop = _experiment_from_fmus(system, step, stop)
    where = system.ssd_label
    if step is None:
        problems.append(Problem(where, None, "DefaultExperiment", "no communication step: the SSD has neither "
                                "cosim's nor libcosim's step annotation and no FMU a default stepSize; give one "
                                "(cosim run --step)"))
    if stop is None:
        problems.append(Problem(where, None, "DefaultExperiment", "no stop time: neither the SSD nor an FMU has a "
                                "DefaultExperiment stopTime; give one (cosim run --stop)"))
    algorithm = algorithm or system.algorithm or "gauss-seidel"
    if algorithm not in ("gauss-seidel", "jacobi"):
        problems.append(Problem(where, None, "DefaultExperiment", f"unknown algorithm '{algorithm}'"))
        algorithm = "gauss-seidel"
    on_nan = system.on_nan if system.on_nan in ("fail", "warn") else "fail"
    participants = _participants(system, "")
    if problems:
        raise ConfigError(problems)
    return RunSpec(
        file=ssp, text=system.ssd_text, name=system.name, description=f"SSP {ssp.name}",
        time=TimeSpec(start if start is not None else system.start, stop, step), algorithm=algorithm,
        on_nan=on_nan, participants=tuple(participants), connections=tuple(system.connections),
        record=None, output_dir=None, formats=("csv",), lines=dict(system.lines), aliases=tuple(system.aliases),
        notes=tuple(system.notes))


def expand_ssp_participants(spec: RunSpec) -> RunSpec:
    """Replace each ``ssp:`` participant of a run file by the participants of its archive.

    Component ``c`` of participant group ``g`` becomes participant ``<prefix>c`` (prefix default
    ``g_``; ``<prefix>sub.c`` for a nested system's component); the archive's connections are
    added; the group's ``parameters`` (``component.variable: value``) replace the archive's
    parameter values. Problems are added to the spec's problems.
    """
    participants: list[ParticipantSpec] = []
    connections = list(spec.connections)
    problems = list(spec.problems)
    lines = dict(spec.lines)
    broken = set(spec.broken)
    aliases, notes = list(spec.aliases), list(spec.notes)
    for pspec in spec.participants:
        if pspec.kind != "ssp":
            participants.append(pspec)
            continue
        prefix = pspec.ssp_prefix if pspec.ssp_prefix is not None else f"{pspec.name}_"
        try:
            system = read_ssp(pspec.ssp, prefix, pspec.parameters, path_prefix=f"{pspec.path}.ssp:")
        except ConfigError as exc:
            problems.extend(exc.problems)
            broken.add(pspec.name)
            continue
        problems.extend(system.problems)
        declared = {p.name: p.path for p in spec.participants if p.kind != "ssp"}
        declared.update({p.name: p.path for p in participants})
        for component in _participants(system, f"{pspec.path}.ssp:"):
            if component.name in declared:
                problems.append(Problem(str(spec.file), spec.lines.get(pspec.path), pspec.path,
                                        f"component '{component.name}' of {pspec.ssp.name} has the name of "
                                        f"participant {declared[component.name]}; give the group a prefix"))
                broken.add(component.name)
                continue
            participants.append(component)
        for c in system.connections:
            # Lines of the SSD would be read as lines of the run file: keep the path only.
            connections.append(replace(c, path=f"{pspec.path}.ssp:{c.path}"))
        aliases.extend(system.aliases)
        notes.extend(system.notes)
    return replace(spec, participants=tuple(participants), connections=tuple(connections),
                   problems=tuple(problems), lines=lines, broken=frozenset(broken), aliases=tuple(aliases),
                   notes=tuple(notes))
