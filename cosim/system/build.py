"""From a parsed run file to a checked system of participants, ready to run.

Everything that needs the FMUs and controllers is checked here, before any participant is
instantiated: FMU files exist and are FMUs, parameters exist and have the right type, controllers
are registered and accept their parameters, step sizes are integer multiples of T_s, roles are
satisfied, connections are valid, recorded signals exist. Every problem is collected with its
file, line and key path and raised at once as one :class:`cosim.errors.ConfigError`.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

from cosim.description.run import ParticipantSpec, RunSpec
from cosim.documents.reader import DocumentReader, join
from cosim.errors import ConfigError, Problem, did_you_mean
from cosim.master.algorithm import FixedStepAlgorithm
from cosim.master.connections import Connection, Endpoint, check_connections, split_signal
from cosim.master.loops import LoopPolicy
from cosim.master.roles import ROLES, Role, interface_problems
from cosim.master.time import step_ratio, to_ticks
from cosim.participants.fmu_archive import FMUInfo
from cosim.system.participant_builders import build_controller, build_fmu, build_source

MAX_STEPS = 10**9  # more communication steps than this need confirm_large: true


@dataclass
class System:
    """A checked run: participants, resolved connections and how to step and record them."""

    spec: RunSpec
    participants: dict[str, Any]
    connections: list[Connection]
    decimation: dict[str, int]
    recorded: list[str]  # participant.variable
    fmus: dict[str, FMUInfo] = field(default_factory=dict)
    aliases: dict[str, str] = field(default_factory=dict)  # recorded column -> the signal it shows

    def algorithm(self, recorded: dict[str, list[str]] | None = None) -> FixedStepAlgorithm:
        """The master algorithm of this system (ordering, NaN policy, loop policy of the spec);
        AlgebraicLoopError for a loop the policy refuses."""
        spec = self.spec
        loops = LoopPolicy(spec.loops.policy, spec.loops.break_at, spec.loops.tolerance, spec.loops.max_iterations)
        return FixedStepAlgorithm(self.participants, self.connections, spec.time.step, self.decimation, recorded,
                                  spec.algorithm, spec.on_nan, loops)


class _Collector(DocumentReader):
    """Problems of the build, located with the run file's key lines (``spec.lines``)."""

    def __init__(self, spec: RunSpec):
        super().__init__(str(spec.file))
        self.lines = spec.lines
        self.set_by = spec.set_by
        self.problems: list[Problem] = list(spec.problems)

    def add(self, path: str, message: str, source: str | None = None) -> None:
        label = self.set_by.get(path)
        if label is not None and source is None:  # a value of --set (or a suite's set:), not of the file
            self.problems.append(Problem(label, None, "", message))
            return
        self.problems.append(Problem(source or self.file, self.line(path), path, message))


def _time_grid(spec: RunSpec, out: _Collector) -> tuple[int | None, int | None]:
    """The communication step and the run length in ticks, or None where they are invalid."""
    from cosim.master.time import TimeResolutionError

    ticks = {}
    for key in ("start", "stop", "step"):
        value = getattr(spec.time, key)
        if value is None:
            ticks[key] = None
            continue
        try:
            ticks[key] = to_ticks(value)
        except (TimeResolutionError, ValueError, OverflowError) as exc:
            out.add(f"time.{key}", f"{value!r} s cannot be a time here: {exc}")
            ticks[key] = None
    base = ticks["step"] if ticks["step"] and ticks["step"] > 0 else None
    span = None
    if ticks["start"] is not None and ticks["stop"] is not None:
        span = ticks["stop"] - ticks["start"]
        if base is not None and span > 0 and span % base:
            out.add("time.stop", f"the run length {span / 1e9:g} s is not a whole number of communication "
                                 f"steps of {base / 1e9:g} s")
        elif base is not None and span // base > MAX_STEPS and not spec.limits.confirm_large:
            out.add("time.stop", f"{span // base:.3g} communication steps ({span / 1e9:g} s of {base / 1e9:g} s) "
                                 f"are out of proportion (more than {MAX_STEPS:.0e}); if that is meant, "
                                 f"confirm with 'confirm_large: true'")
    return base, span


def _decimation(spec: ParticipantSpec, participant, base: int | None, out: _Collector,
                span: int | None = None) -> int:
    if base is None:
        return 1
    if spec.kind == "controller":
        if spec.step is not None:
            out.add(join(spec.path, "step"), "a controller steps at its sample_period; set that parameter instead")
        step = participant.step_size
        where = join(spec.path, "parameters")
        what = f"sample_period {step} s"
    else:
        if spec.step is None:
            return 1
        step = spec.step
        where = join(spec.path, "step")
        what = f"step {step} s"
    try:
        ratio = step_ratio(to_ticks(step), base)
    except ValueError:
        ratio = None
    if ratio is None:
        out.add(where, f"{what} is not a positive integer multiple of the communication step "
                       f"time.step = {base / 1e9:g} s")
        return 1
    if spec.kind != "controller" and span is not None and span > 0 and span % (ratio * base):
        # (a controller's last sample may hold past the stop time; an FMU cannot step past it)
        out.add(where, f"{what} does not divide the run length {span / 1e9:g} s: its last step would end "
                       f"past the stop time")
    return ratio


def _role_problems(spec: ParticipantSpec, participant, out: _Collector) -> None:
    roles: list[tuple[str, Role]] = []
    if spec.role is not None:
        if spec.role not in ROLES:
            hint = did_you_mean(spec.role, list(ROLES))
            out.add(join(spec.path, "role"), f"unknown role '{spec.role}'{hint}; known: {', '.join(ROLES)}")
        else:
            roles.append((join(spec.path, "role"), ROLES[spec.role]))
    if spec.requires_inputs or spec.requires_outputs:
        roles.append((join(spec.path, "requires"), Role(
            f"{spec.name}.requires", {n: "" for n in spec.requires_inputs},
            {n: "" for n in spec.requires_outputs})))
    what = spec.fmu.name if spec.fmu is not None else spec.controller or "source"
    for path, role in roles:
        for message in interface_problems(role, participant.inputs, participant.outputs):
            out.add(path, f"participant '{spec.name}' ({what}) {message}")


def _record_list(spec: RunSpec, participants: dict[str, Any], out: _Collector) -> list[str]:
    if spec.record is None:
        return [f"{n}.{v}" for n, p in participants.items() for v in p.outputs]
    result = []
    for i, item in enumerate(spec.record):
        path = f"record[{i}]"
        name, variable = split_signal(item, [p.name for p in spec.participants])
        dot = "." if variable else ""
        if dot and name not in participants and (name in spec.broken or any(p.name == name for p in spec.participants)):
            continue  # that participant already has a problem of its own
        if not dot or name not in participants:
            out.add(path, f"'{item}' does not name a participant output (participant.variable)"
                    if not dot else f"no participant named '{name}'")
            continue
        outputs = participants[name].outputs
        array = getattr(participants[name], "arrays", {}).get(variable)
        if variable == "*":
            result.extend(f"{name}.{v}" for v in outputs if f"{name}.{v}" not in result)
        elif array is not None and array[0] in outputs:  # a whole array: every element
            result.extend(f"{name}.{e}" for e in array if f"{name}.{e}" not in result)
        elif variable in outputs:
            if item not in result:
                result.append(item)
        else:
            hint = did_you_mean(variable, list(outputs))
            out.add(path, f"participant '{name}' has no output '{variable}'{hint}")
    return result


def _driven_inputs(spec: RunSpec, source: ParticipantSpec,
                   built: dict[str, Any]) -> tuple[dict[str, Any], dict[str, tuple[str, dict[str, int]]]]:
    """Signal name -> the input Variable that a connection from it drives (built participants), and
    signal name -> (enumeration type, its items) when that input is an FMU's Enumeration."""
    driven, items = {}, {}
    names = [p.name for p in spec.participants]
    for cspec in spec.connections:
        try:
            a, b = Endpoint.parse(cspec.source, names), Endpoint.parse(cspec.target, names)
        except ValueError:
            continue
        target = built.get(b.participant)
        if a.participant == source.name and target is not None and b.variable in target.inputs:
            variable = driven.setdefault(a.variable, target.inputs[b.variable])
            enumerations = getattr(getattr(target, "info", None), "enumerations", {})
            if variable.fmi_type == "Enumeration" and enumerations.get(variable.declared_type or ""):
                items.setdefault(a.variable, (variable.declared_type, enumerations[variable.declared_type]))
    return driven, items


def _build_participants(spec: RunSpec, out: _Collector, infos: dict[str, FMUInfo]) -> dict[str, Any]:
    """Every participant in declaration order; sources last, once the inputs they drive are known."""
    built: dict[str, Any] = {}
    for pspec in spec.participants:
        if pspec.name in spec.broken or pspec.kind == "source":
            continue
        participant = build_fmu(pspec, out, infos) if pspec.kind == "fmu" else build_controller(pspec, out)
        if participant is not None:
            built[pspec.name] = participant
    for pspec in spec.participants:
        if pspec.kind == "source" and pspec.name not in spec.broken:
            participant = build_source(pspec, out, *_driven_inputs(spec, pspec, built))
            if participant is not None:
                built[pspec.name] = participant
    return {p.name: built[p.name] for p in spec.participants if p.name in built}


def _once_per_process(spec: RunSpec, infos: dict[str, FMUInfo], out: _Collector) -> None:
    """An FMU that can be instantiated only once per process (canBeInstantiatedOnlyOncePerProcess)
    cannot be two participants of one run."""
    by_fmu: dict[str, list[str]] = {}
    for name, info in infos.items():
        if info.instantiate_once_per_process:
            by_fmu.setdefault(info.sha256, []).append(name)
    paths = {p.name: p.path for p in spec.participants}
    for names in by_fmu.values():
        for name in names[1:]:
            out.add(join(paths[name], "fmu"), f"{infos[name].path.name} can be instantiated only once per process "
                                              f"(canBeInstantiatedOnlyOncePerProcess) and participant "
                                              f"'{names[0]}' already runs it")


def _expand_arrays(participants: dict[str, Any], connections: list[Connection], paths: list[str],
                   out: _Collector) -> tuple[list[Connection], list[str]]:
    """A connection between two whole arrays of equal shape becomes one per element."""
    result, result_paths = [], []
    for c, path in zip(connections, paths):
        ends = [(e, getattr(participants.get(e.participant), "arrays", {}).get(e.variable)) for e in (c.source, c.target)]
        (source, source_elements), (target, target_elements) = ends
        if source_elements is None and target_elements is None:
            result.append(c)
            result_paths.append(path)
            continue
        if source_elements is None or target_elements is None or len(source_elements) != len(target_elements):
            sizes = [f"{e} has {len(x) if x is not None else 'no'} elements" for e, x in ends]
            out.add(path, f"an array connects element-wise to an array of the same size: {' but '.join(sizes)} "
                          f"(connect elements such as {source}[1] instead)")
            continue
        for a, b in zip(source_elements, target_elements):
            result.append(replace(c, source=Endpoint(source.participant, a), target=Endpoint(target.participant, b)))
            result_paths.append(path)
    return result, result_paths


def _overridden_driven_inputs(spec: RunSpec, participants: dict[str, Any], connections: list[Connection],
                              out: _Collector) -> None:
    """``--set plant.u=1`` where a connection drives plant.u would be overwritten before the first
    step, and run.json would say it was applied: refused."""
    drivers = {(c.target.participant, c.target.variable): c.source for c in connections}
    for pspec in spec.participants:
        participant = participants.get(pspec.name)
        for key in pspec.parameters:
            path = f"{pspec.path}.parameters.{key}"
            source = drivers.get((pspec.name, key))
            if path in spec.set_by and participant is not None and key in participant.inputs and source is not None:
                out.add(path, f"input '{key}' of '{pspec.name}' is driven by {source.participant}.{source.variable}: "
                              f"a value set here would be overwritten before the first step")


def _reference_previews(spec: RunSpec, participants: dict[str, Any], connections: list[Connection],
                        out: _Collector) -> None:
    """A controller with ``reference_preview: true`` gets the reference over its horizon: the
    profile of the source signal that drives its ``v_ref`` (with the connection's scale and offset)."""
    from cosim.participants.sources import Profile, SourceParticipant

    for pspec in spec.participants:
        controller = getattr(participants.get(pspec.name), "controller", None)
        if not getattr(getattr(controller, "config", None), "reference_preview", False):
            continue
        where = join(join(pspec.path, "parameters"), "reference_preview")
        driver = next((c for c in connections if (c.target.participant, c.target.variable) == (pspec.name, "v_ref")),
                      None)
        source = participants.get(driver.source.participant) if driver is not None else None
        profile = source.profiles.get(driver.source.variable) if isinstance(source, SourceParticipant) else None
        if not isinstance(profile, Profile):
            out.add(where, f"reference_preview needs {pspec.name}.v_ref driven by a source participant's Real profile "
                           f"(the reference over the horizon is that profile's); it is driven by "
                           f"{driver.source if driver is not None else 'nothing'}")
            continue
        scale, offset = driver.scale, driver.offset
        controller.reference_profile = profile if (scale, offset) == (1.0, 0.0) else (
            lambda t, p=profile, a=scale, b=offset: a * p(t) + b)


def build_system(spec: RunSpec) -> System:
    """Check everything and build the participants; ConfigError listing every problem."""
    if any(p.kind == "ssp" for p in spec.participants):
        from cosim.ssp import expand_ssp_participants

        spec = expand_ssp_participants(spec)  # ssp: participants -> their FMUs and connections
    out = _Collector(spec)
    base, span = _time_grid(spec, out)  # None: the time grid has a problem (reported)
    infos: dict[str, FMUInfo] = {}
    participants = _build_participants(spec, out, infos)
    _once_per_process(spec, infos, out)
    decimation: dict[str, int] = {}
    for pspec in spec.participants:
        if pspec.name in participants:
            decimation[pspec.name] = _decimation(pspec, participants[pspec.name], base, out, span)
            _role_problems(pspec, participants[pspec.name], out)

    declared = {p.name for p in spec.participants} | set(spec.broken)
    connections = []
    connection_paths = []
    for cspec in spec.connections:
        try:
            source, target = Endpoint.parse(cspec.source, declared), Endpoint.parse(cspec.target, declared)
        except ValueError:
            continue  # reported by the schema
        if any(end.participant not in participants and end.participant in declared for end in (source, target)):
            continue  # that participant already has a problem of its own
        connections.append(Connection(source, target, cspec.scale, cspec.offset, cspec.convert, cspec.explicit,
                                      mapping=cspec.mapping))
        connection_paths.append(cspec.path)
    connections, connection_paths = _expand_arrays(participants, connections, connection_paths, out)
    resolved, problems = check_connections(participants, connections)
    for problem in problems:
        path = connection_paths[problem.index]
        out.add(join(path, problem.field) if problem.field else path, problem.message)

    _overridden_driven_inputs(spec, participants, resolved, out)
    _reference_previews(spec, participants, resolved, out)
    recorded = _record_list(spec, participants, out)
    if spec.metrics is not None and not out.problems:
        from cosim.report.metrics import METRICS

        missing = [s for s in METRICS[spec.metrics["kind"]].required(spec.metrics) if s not in recorded]
        if missing:
            out.add("metrics", f"metrics '{spec.metrics['kind']}' need recorded signals: {', '.join(missing)}")
        after = spec.metrics.get("after")
        if after is not None and (not isinstance(after, (int, float)) or isinstance(after, bool)
                                  or (spec.time.stop is not None and after >= spec.time.stop)):
            out.add("metrics.after", f"must be a time before time.stop = {spec.time.stop} s, got {after!r}")
    aliases = _aliases(spec, participants, recorded, out)
    if out.problems:
        raise ConfigError(out.problems)
    return System(spec, participants, resolved, decimation, recorded, infos, aliases)


def _aliases(spec: RunSpec, participants: dict[str, Any], recorded: list[str], out: _Collector) -> dict[str, str]:
    """Columns recorded under another name (an SSP system's outputs: ``root.y`` shows ``c.x``)."""
    aliases = {}
    names = list(participants)
    for column, signal in spec.aliases:
        name, variable = split_signal(signal, names)
        if name not in participants or variable not in participants[name].outputs:
            out.add("record", f"'{column}' would show '{signal}', which is not a participant output")
            continue
        if column in recorded or column in aliases:
            out.add("record", f"'{column}' names a recorded signal already")
            continue
        aliases[column] = signal
        if signal not in recorded:
            recorded.append(signal)
    return aliases
