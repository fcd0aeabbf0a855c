"""An SSP as a run description: ``cosim run SYSTEM.ssp`` and the ``ssp:`` participants of run files.

Each ``ssd:Component`` becomes an FMU participant, each ``ssd:Connection`` a connection, the
default experiment the time grid; nothing is built here (:mod:`cosim.system` does that).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from cosim.description.run import ParticipantSpec, RunSpec, TimeSpec
from cosim.errors import ConfigError, Problem
from cosim.ssp.archive import SSD_FILE
from cosim.ssp.document import ImportedSystem
from cosim.ssp.ssd import read_ssp


def _participants(system: ImportedSystem, group_path: str) -> list[ParticipantSpec]:
    result = []
    for component in system.components.values():
        result.append(ParticipantSpec(
            name=component.participant, path=f"{group_path}{component.path}", kind="fmu", fmu=component.fmu,
            parameters=dict(component.parameters), step=component.step))
    return result


def load_ssp_run(ssp: Path | str, step: float | None = None, stop: float | None = None,
                 algorithm: str | None = None, start: float | None = None) -> RunSpec:
    """A :class:`RunSpec` for ``cosim run SYSTEM.ssp``; ConfigError listing every problem."""
    ssp = Path(ssp)
    system = read_ssp(ssp)
    problems = list(system.problems)
    step = step if step is not None else system.step
    stop = stop if stop is not None else system.stop
    where = f"{ssp}!{SSD_FILE}"
    if step is None:
        problems.append(Problem(where, None, "DefaultExperiment", "no communication step: the SSD has neither "
                                "cosim's nor libcosim's step annotation; give one (cosim run --step)"))
    if stop is None:
        problems.append(Problem(where, None, "DefaultExperiment", "no stop time: the SSD has no "
                                "DefaultExperiment stopTime; give one (cosim run --stop)"))
    algorithm = algorithm or system.algorithm or "gauss-seidel"
    if algorithm not in ("gauss-seidel", "jacobi"):
        problems.append(Problem(where, None, "DefaultExperiment", f"unknown algorithm '{algorithm}'"))
        algorithm = "gauss-seidel"
    on_nan = system.on_nan if system.on_nan in ("fail", "warn") else "fail"
    if problems:
        raise ConfigError(problems)
    return RunSpec(
        file=ssp, text=system.ssd_text, name=system.name, description=f"SSP {ssp.name}",
        time=TimeSpec(start if start is not None else system.start, stop, step), algorithm=algorithm,
        on_nan=on_nan, participants=tuple(_participants(system, "")), connections=tuple(system.connections),
        record=None, output_dir=None, formats=("csv",), lines=dict(system.lines))


def expand_ssp_participants(spec: RunSpec) -> RunSpec:
    """Replace each ``ssp:`` participant of a run file by the FMU participants of its archive.

    Component ``c`` of participant group ``g`` becomes participant ``<prefix>c`` (prefix default
    ``g_``); the archive's connections are added; the group's ``parameters`` (``component.variable:
    value``) replace the archive's parameter values. Problems are added to the spec's problems.
    """
    participants: list[ParticipantSpec] = []
    connections = list(spec.connections)
    problems = list(spec.problems)
    lines = dict(spec.lines)
    broken = set(spec.broken)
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
    return replace(spec, participants=tuple(participants), connections=tuple(connections),
                   problems=tuple(problems), lines=lines, broken=frozenset(broken))
