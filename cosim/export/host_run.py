"""Run a system of FMUs in the C host (:mod:`cosim.fmubuild.host`), on any platform it was built for.

:func:`run_in_host` writes the host's plan from a built system (the same participants, start
values, connections with their scale and offset, and recorded Real outputs as ``cosim run``
uses), unpacks each FMU, runs the host (natively, under qemu-aarch64 or under wine) and reads
its CSV back as a DataFrame with cosim's column names, in cosim's recording convention (a sampled
controller's command in the row of the time it was computed). The host is a Jacobi master, so its
reference in cosim is ``algorithm: jacobi``; every participant must be an FMI 2.0 Co-Simulation
FMU stepping at T_s, and every connection Real to Real without a value map (anything else is
refused by name).
"""

from __future__ import annotations

import subprocess
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from cosim.documents import scratch
from cosim.errors import CosimError
from cosim.master.time import to_ticks


class HostRunError(CosimError):
    """The system cannot run in the C host, or the host failed (its message attached)."""


@dataclass(frozen=True)
class HostPlan:
    """The plan file and what its columns are."""

    path: Path
    columns: list[str]  # participant.variable, in the CSV's order after "time"


def _real(variable, where: str) -> None:
    if variable.type != "Real":
        raise HostRunError(f"{where}: the C host exchanges Real variables only, this one is {variable.type}")


def write_plan(system, folder: Path, timing: tuple[str, ...] = ()) -> HostPlan:
    """Unpack the system's FMUs into ``folder`` and write ``folder/plan.txt``; ``timing`` names the
    participants whose ``fmi2DoStep`` wall time [s] is recorded as column ``<name>.doStep_seconds``."""
    from cosim.participants.fmu import FMUParticipant
    from cosim.participants.fmu_archive import safe_extract

    spec = system.spec
    lines = [f"time {to_ticks(spec.time.start)} {to_ticks(spec.time.stop)} {to_ticks(spec.time.step)}"]
    for name, participant in system.participants.items():
        if not isinstance(participant, FMUParticipant) or participant.interface != "co-simulation":
            raise HostRunError(f"participant '{name}': the C host runs FMU Co-Simulation participants only")
        info = participant.info
        if info.fmi_version != 2:
            raise HostRunError(f"participant '{name}': the C host runs FMI 2.0 FMUs, this one is FMI "
                               f"{info.fmi_version}.0")
        if system.decimation.get(name, 1) != 1:
            raise HostRunError(f"participant '{name}': the C host steps every FMU at T_s (no 'step:')")
        unpacked = Path(folder) / "fmus" / name.replace(".", "_")
        safe_extract(participant.path, unpacked)
        lines.append(f"fmu {name.replace('.', '_')} {unpacked.resolve().as_posix()} {info.model_identifier} {info.token}")
        for key, value in participant.start_values.items():
            variable = info.variables[key]
            kind = {"Real": "real", "Integer": "integer", "Enumeration": "integer", "Boolean": "boolean"}.get(
                variable.type)
            if kind is None:
                raise HostRunError(f"participant '{name}': start value of '{key}' is {variable.type}; the C host "
                                   f"sets Real, Integer, Enumeration and Boolean values")
            number = float(value) if kind == "real" else int(value)
            lines.append(f"{kind} {name.replace('.', '_')} {info.value_references[key]} {number!r}")
    for c in system.connections:
        where = f"connection {c.source} -> {c.target}"
        if c.mapping or c.cast:
            raise HostRunError(f"{where}: the C host has no value maps or type conversions")
        source = system.participants[c.source.participant]
        target = system.participants[c.target.participant]
        _real(source.info.variables[c.source.variable], where)
        _real(target.info.variables[c.target.variable], where)
        lines.append(f"connect {c.source.participant.replace('.', '_')} "
                     f"{source.info.value_references[c.source.variable]} "
                     f"{c.target.participant.replace('.', '_')} {target.info.value_references[c.target.variable]} "
                     f"{float(c.scale)!r} {float(c.offset)!r}")
    columns = []
    for signal in system.recorded:
        participant_name, variable_name = signal.rsplit(".", 1)
        participant = system.participants[participant_name]
        variable = participant.info.variables[variable_name]
        if variable.type != "Real":
            continue  # the host records Real outputs
        columns.append(signal)
        lines.append(f"record {participant_name.replace('.', '_')} "
                     f"{participant.info.value_references[variable_name]} {signal}")
    for name in timing:
        if name not in system.participants:
            raise HostRunError(f"timing: no participant named '{name}'")
        columns.append(f"{name}.doStep_seconds")
        lines.append(f"timing {name.replace('.', '_')} {name}.doStep_seconds")
    plan = Path(folder) / "plan.txt"
    plan.write_text("\n".join(lines) + "\n")
    return HostPlan(plan, columns)


def run_in_host(system, platform: str = "native", source_dir: Path | None = None,
                build_dir: Path | None = None, timeout: float = 600.0, timing: tuple[str, ...] = ()) -> pd.DataFrame:
    """The results of ``system`` run by the C host built for ``platform`` (a platform tuple or
    ``native``): ``time`` and the recorded Real outputs, one row per communication point."""
    from cosim.fmubuild.build import default_build_dir, default_source_dir
    from cosim.fmubuild.host import build_host, host_command, host_environment
    from cosim.fmubuild.platforms import resolve_platforms

    target = resolve_platforms(platform)
    if len(target) != 1:
        raise HostRunError(f"run_in_host takes one platform, not {platform!r}")
    source_dir = Path(source_dir) if source_dir else default_source_dir()
    build_dir = Path(build_dir) if build_dir else default_build_dir(source_dir)
    executable = build_host(target[0], source_dir, build_dir)
    with scratch.temporary("cosim-host-") as tmp:
        plan = write_plan(system, Path(tmp), timing)
        out = Path(tmp) / "results.csv"
        command = [*host_command(target[0], executable), str(plan.path), str(out)]
        done = subprocess.run(command, capture_output=True, text=True, timeout=timeout, env=host_environment())
        if done.returncode != 0:
            raise HostRunError(f"the C host ({target[0].name}) failed with exit code {done.returncode}: "
                               f"{done.stderr.strip()[-2000:]}")
        frame = pd.read_csv(out)
    return _decisions_in_their_rows(frame, system, plan.columns)


def _decisions_in_their_rows(frame: pd.DataFrame, system, columns: list[str]) -> pd.DataFrame:
    """cosim's recording convention (docs/orchestrator.md, "Recording"): the host records every
    output after each step; the command a sampled controller FMU computed at t_k comes with the
    row of t_{k+1} and moves to the row of t_k (the last row keeps its own)."""
    from cosim.master.connections import split_signal
    from cosim.master.participant import sampled_participants

    shifted = sampled_participants(system)
    sampled = [c for c in columns if not c.endswith(".doStep_seconds")
               and split_signal(c, list(system.participants))[0] in shifted]
    if sampled and len(frame) > 1:
        frame.loc[: len(frame) - 2, sampled] = frame[sampled].iloc[1:].to_numpy()
    return frame
