"""The run-file schema: YAML -> frozen dataclasses, with every structural problem listed.

A run file (see ``docs/run-files.md``)::

    name: demo                      # optional, default: the file's stem
    description: ...                # optional
    time: {start: 0, stop: 60, step: 0.1}     # step = communication step T_s [s]
    algorithm: gauss-seidel         # or jacobi
    on_nan: fail                    # or warn
    participants:
      plant:  {fmu: ../fmus/build/VehicleLongitudinal.fmu, role: longitudinal_plant,
               parameters: {m: 1500}, step: 0.1}
      ctrl:   {controller: pi_speed, parameters: {kp: 0.8}}
      road:   {source: {theta: {profile: piecewise_linear, times: [0, 10], values: [0, 0.1], unit: rad}}}
    connections:
      - {from: plant.v, to: ctrl.v}
    record: [plant.v, ctrl.u]       # or 'all' (default): every output of every participant
    output: {dir: out/demo, format: [csv, parquet]}

Paths of FMUs and CSV files are relative to the run file. This module checks structure and
types only; :mod:`cosim.system.build` checks what needs the FMUs and controllers.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

from cosim.description.run import (
    FORMATS,
    NAME_PATTERN,
    PROFILE_KINDS,
    ConnectionSpec,
    Limits,
    LoopSpec,
    ParticipantSpec,
    RunSpec,
    SignalSpec,
    TimeSpec,
)
from cosim.documents.kinds import expect_kind
from cosim.documents.loader import LineDict, parse_yaml, read_text_bounded
from cosim.documents.reader import DocumentReader, describe, join, value_shape_problem
from cosim.errors import FMUBuildError, with_article


def _parameters(reader: DocumentReader, node: LineDict, path: str) -> dict[str, Any]:
    if "parameters" not in node:
        return {}
    value = node["parameters"]
    p = join(path, "parameters")
    if not isinstance(value, dict):
        reader.add(p, node.line_of("parameters"), "expected a mapping of parameter names to values")
        return {}
    result = {}
    for key, item in value.items():
        reader.lines[join(p, str(key))] = value.line_of(key)
        problem = value_shape_problem(item)
        if problem:
            reader.add(join(p, str(key)), value.line_of(key), problem)
            continue
        result[str(key)] = list(item) if isinstance(item, list) else item
    return result


SIGNAL_TYPES = ("Float64", "Float32", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64",
                "Boolean", "String", "Enumeration", "Real", "Integer")


def _scalar_list(reader: DocumentReader, node: LineDict, key: str, path: str, numeric: bool) -> list | None:
    """A list of numbers (a Real signal) or of scalars (booleans, integers, strings)."""
    if numeric:
        return reader.number_list(node, key, path)
    value = node.get(key)
    if not isinstance(value, list) or any(isinstance(v, (dict, list)) or v is None for v in value):
        reader.add(join(path, key), node.line_of(key), f"expected a list of values, got {describe(value)}")
        return None
    return list(value)


def _signal(reader: DocumentReader, name: str, node: Any, path: str, line: int | None, base: Path) -> SignalSpec | None:
    if isinstance(node, (int, float)) and not isinstance(node, bool):
        return SignalSpec(name, path, "constant", value=float(node))
    common = ("unit", "description", "type")
    node = reader.mapping(node, path, line, required=("profile",),
                          optional=("times", "values", "value", "file", "column", "time_column",
                                    "interpolation", *common))
    if node is None:
        return None
    profile = reader.string(node, "profile", path, choices=PROFILE_KINDS)
    unit = reader.string(node, "unit", path, default="")
    description = reader.string(node, "description", path, default="")
    vtype = reader.string(node, "type", path, choices=SIGNAL_TYPES)
    vtype = {"Real": "Float64", "Integer": "Int32"}.get(vtype, vtype)
    numeric = vtype is None or vtype in ("Float64", "Float32")
    spec = dict(name=name, path=path, profile=profile or "constant", unit=unit, description=description, type=vtype)
    if profile in ("piecewise_linear", "step"):
        for key in ("times", "values"):
            if key not in node:
                reader.add(path, node.line, f"profile '{profile}' needs '{key}'")
        times = reader.number_list(node, "times", path) or []
        values = (_scalar_list(reader, node, "values", path, numeric) if "values" in node else None) or []
        if times and values and len(times) != len(values):
            reader.add(join(path, "values"), node.line_of("values"),
                       f"has {len(values)} entries but times has {len(times)}")
        elif times and any(b < a for a, b in zip(times, times[1:])):
            reader.add(join(path, "times"), node.line_of("times"),
                       "must not decrease (a repeated time is a step at that instant)")
        if profile == "piecewise_linear" and not numeric:
            reader.add(join(path, "profile"), node.line_of("profile"),
                       f"{with_article(vtype)} signal holds its values: use profile 'step'")
        return SignalSpec(**spec, times=tuple(times), values=tuple(values),
                          interpolation="linear" if profile == "piecewise_linear" else "step")
    if profile == "constant":
        if "value" not in node:
            reader.add(path, node.line, "profile 'constant' needs 'value'")
        if numeric:
            return SignalSpec(**spec, value=reader.number(node, "value", path, default=0.0))
        value = node.get("value")
        if isinstance(value, (dict, list)) or value is None:
            reader.add(join(path, "value"), node.line_of("value"), f"expected a value, got {describe(value)}")
        return SignalSpec(**spec, value=value)
    if profile == "csv":
        for key in ("file", "column"):
            if key not in node:
                reader.add(path, node.line, f"profile 'csv' needs '{key}'")
        file = reader.string(node, "file", path)
        return SignalSpec(**spec, file=Path(os.path.normpath(base / file)) if file else None,
                          column=reader.string(node, "column", path),
                          time_column=reader.string(node, "time_column", path, default="time"),
                          interpolation=reader.string(node, "interpolation", path, default=None,
                                                      choices=("linear", "step")))
    return None


def _participant(reader: DocumentReader, name: Any, node: Any, path: str, line: int | None, base: Path) -> ParticipantSpec | None:
    if not isinstance(name, str) or not NAME_PATTERN.match(name):
        reader.add(path, line, f"participant name {name!r} must be an identifier (letters, digits, _)")
        return None
    kinds = [k for k in ("fmu", "controller", "source", "ssp") if isinstance(node, dict) and k in node]
    node = reader.mapping(node, path, line, optional=(
        "fmu", "controller", "source", "ssp", "prefix", "parameters", "step", "role", "requires", "logging",
        "description", "interface", "tolerance"))
    if node is None:
        return None
    if len(kinds) != 1:
        reader.add(path, node.line, "a participant needs exactly one of 'fmu', 'controller', 'source' or 'ssp'"
                   + (f" (found {', '.join(kinds)})" if kinds else ""))
        return None
    if "prefix" in node and kinds[0] != "ssp":
        reader.add(join(path, "prefix"), node.line_of("prefix"), "'prefix' is for 'ssp' participants only")
    kind = kinds[0]
    requires_inputs: list[str] = []
    requires_outputs: list[str] = []
    if "requires" in node:
        req = reader.mapping(node["requires"], join(path, "requires"), node.line_of("requires"),
                             optional=("inputs", "outputs"))
        requires_inputs = reader.string_list(req, "inputs", join(path, "requires")) or []
        requires_outputs = reader.string_list(req, "outputs", join(path, "requires")) or []
    spec: dict[str, Any] = dict(
        name=name, path=path, kind=kind, parameters=_parameters(reader, node, path),
        step=reader.number(node, "step", path, positive=True), role=reader.string(node, "role", path),
        requires_inputs=tuple(requires_inputs), requires_outputs=tuple(requires_outputs),
        logging=bool(reader.boolean(node, "logging", path, default=False)))
    for key in ("logging", "interface", "tolerance"):
        if kind != "fmu" and key in node:
            reader.add(join(path, key), node.line_of(key), f"{key} applies to FMU participants only")
    if kind == "fmu":
        spec["interface"] = reader.string(node, "interface", path, choices=("co-simulation", "model-exchange"))
        spec["tolerance"] = reader.number(node, "tolerance", path, positive=True)
        fmu = reader.string(node, "fmu", path)
        if fmu is not None and not fmu.strip():
            reader.add(join(path, "fmu"), node.line_of("fmu"), "expected the path of an .fmu file, got an empty string")
            return None
        spec["fmu"] = None
        if fmu:
            from cosim.fmubuild.builtin import fmu_reference

            try:
                spec["fmu"] = fmu_reference(fmu, base)
            except FMUBuildError as exc:  # an unknown builtin: name, or no compiler to build it
                reader.add(join(path, "fmu"), node.line_of("fmu"), str(exc))
                return None
    elif kind == "controller":
        spec["controller"] = reader.string(node, "controller", path)
    elif kind == "ssp":  # a system of FMUs from an .ssp archive (cosim.ssp.expand_ssp_participants)
        ssp = reader.string(node, "ssp", path)
        spec["ssp"] = Path(os.path.normpath(base / ssp)) if ssp else None
        prefix = reader.string(node, "prefix", path)
        if prefix is not None and prefix and not NAME_PATTERN.match(prefix):
            reader.add(join(path, "prefix"), node.line_of("prefix"), f"prefix {prefix!r} must be an identifier")
        spec["ssp_prefix"] = prefix
    else:
        signals_node = node["source"]
        spath = join(path, "source")
        if not isinstance(signals_node, dict) or not signals_node:
            reader.add(spath, node.line_of("source"), "expected a mapping of signal names to profiles")
            return None
        signals = []
        for key, value in signals_node.items():
            kpath = join(spath, str(key))
            reader.lines[kpath] = signals_node.line_of(key)
            if not isinstance(key, str) or not NAME_PATTERN.match(key):
                reader.add(kpath, signals_node.line_of(key), f"signal name {key!r} must be an identifier")
                continue
            signal = _signal(reader, key, value, kpath, signals_node.line_of(key), base)
            if signal is not None:
                signals.append(signal)
        spec["signals"] = tuple(signals)
        if spec["parameters"]:
            reader.add(join(path, "parameters"), node.line_of("parameters"), "a source has no parameters")
    return ParticipantSpec(**spec)


def _connection(reader: DocumentReader, node: Any, path: str, line: int | None) -> ConnectionSpec | None:
    node = reader.mapping(node, path, line, required=("from", "to"), optional=("scale", "offset", "convert", "map"))
    if node is None:
        return None
    source = reader.string(node, "from", path)
    target = reader.string(node, "to", path)
    for key, value in (("from", source), ("to", target)):
        if value is not None and "." not in value:
            reader.add(join(path, key), node.line_of(key), f"'{value}' is not of the form participant.variable")
    convert = reader.string(node, "convert", path, choices=("auto", "real", "integer", "boolean"))
    explicit = [k for k in ("scale", "offset") if k in node]
    if convert == "auto" and explicit:
        reader.add(join(path, "convert"), node.line_of("convert"),
                   f"convert: auto takes the conversion from the units; remove {' and '.join(explicit)} or convert")
    factors = {}
    for key, default in (("scale", 1.0), ("offset", 0.0)):
        value = reader.number(node, key, path, default=default)
        if value is not None and not math.isfinite(value):
            reader.add(join(path, key), node.line_of(key), f"must be a finite number, got {value}")
            value = default
        factors[key] = value
    mapping = _value_map(reader, node, path, explicit or convert)
    return ConnectionSpec(path, source or "", target or "", factors["scale"], factors["offset"], convert,
                          bool(explicit), mapping)


def _value_map(reader: DocumentReader, node: LineDict, path: str, other) -> tuple:
    """``map: {1: 3, 3: 1}``: source values replaced by target values (Boolean, Integer and
    Enumeration connections; values it does not list pass unchanged)."""
    if "map" not in node:
        return ()
    value = node["map"]
    where = join(path, "map")
    if not isinstance(value, dict) or not value:
        reader.add(where, node.line_of("map"), "expected a mapping of source values to target values")
        return ()
    if other:
        reader.add(where, node.line_of("map"), "a value map cannot be combined with scale, offset or convert")
        return ()
    pairs = []
    for key, target in value.items():
        if not all(isinstance(v, (bool, int)) for v in (key, target)):
            reader.add(where, node.line_of("map"), f"map values are booleans or integers (enumeration values), got "
                                                   f"{describe(key)} -> {describe(target)}")
            return ()
        pairs.append((key, target))
    return tuple(pairs)


def _metrics(reader: DocumentReader, top: LineDict) -> dict[str, Any] | None:
    if "metrics" not in top:
        return None
    from cosim.report.metrics import METRICS

    node = top["metrics"]
    if isinstance(node, str):
        node_kind, options = node, {}
    elif isinstance(node, dict) and not isinstance(node.get("kind"), str):
        reader.add("metrics.kind", node.line_of("kind") if "kind" in node else top.line_of("metrics"),
                   f"expected the name of a metrics kind ({', '.join(METRICS)})")
        return None
    else:
        kind_options = sorted({o for k in METRICS.values() for o in k.options})
        node = reader.mapping(node, "metrics", top.line_of("metrics"), required=("kind",), optional=kind_options)
        if node is None:
            return None
        node_kind, options = node.get("kind"), {k: v for k, v in node.items() if k != "kind"}
    if node_kind not in METRICS:
        reader.add("metrics.kind", top.line_of("metrics"),
                   f"unknown metrics kind {node_kind!r}; known: {', '.join(METRICS)}")
        return None
    allowed = METRICS[node_kind].options
    for key in options:
        if key not in allowed:
            reader.add_at(f"metrics.{key}", f"not an option of metrics kind '{node_kind}' ({', '.join(allowed)})")
    return {"kind": node_kind, **options}


def parse_run(data: Any, file: Path, text: str = "") -> RunSpec:
    """Validate the structure of a parsed run file; ConfigError listing every problem."""
    file = Path(file)
    expect_kind(data, str(file), "run")
    reader = DocumentReader(str(file))
    top = reader.mapping(data, "", getattr(data, "line", 1), required=("time", "participants"),
                         optional=("kind", "name", "description", "algorithm", "on_nan", "connections",
                                   "record", "output", "metrics", "timeout", "confirm_large", "loops"))
    if top is None:
        reader.raise_if_problems()
    base = file.parent
    tnode = reader.mapping(top.get("time"), "time", top.line_of("time"), required=("stop", "step"), optional=("start",)) \
        if "time" in top else None
    start = reader.number(tnode, "start", "time", default=0.0)
    stop = reader.number(tnode, "stop", "time")
    step = reader.number(tnode, "step", "time")
    values = {"start": start, "stop": stop, "step": step}
    for key, value in values.items():
        if value is not None and not math.isfinite(value):
            reader.add(f"time.{key}", tnode.line_of(key), f"must be a finite number of seconds, got {value}")
            values[key] = None
        elif key == "step" and value is not None and not value > 0:
            reader.add("time.step", tnode.line_of("step"), f"must be > 0, got {value!r}")
            values[key] = None
    start, stop, step = values["start"], values["stop"], values["step"]
    if stop is not None and start is not None and stop <= start:
        reader.add("time.stop", tnode.line_of("stop"), f"must be after time.start ({start}), got {stop}")

    participants: list[ParticipantSpec] = []
    broken: set[str] = set()
    pnode = top.get("participants")
    if "participants" in top:
        if not isinstance(pnode, dict) or not pnode:
            reader.add("participants", top.line_of("participants"), "expected a mapping of participant names to definitions")
        else:
            for name, value in pnode.items():
                path = join("participants", str(name))
                before = len(reader.problems)
                spec = _participant(reader, name, value, path, pnode.line_of(name), base)
                if spec is not None:
                    participants.append(spec)
                if spec is None or len(reader.problems) > before:
                    broken.add(str(name))

    connections: list[ConnectionSpec] = []
    cnode = top.get("connections") or []
    if not isinstance(cnode, list):
        reader.add("connections", top.line_of("connections"), "expected a list of {from, to} mappings")
    else:
        for i, item in enumerate(cnode):
            path = join("connections", i)
            line = cnode.line_of(i) if hasattr(cnode, "line_of") else None
            reader.lines[path] = line
            spec = _connection(reader, item, path, line)
            if spec is not None:
                connections.append(spec)

    record: list[str] | None = None
    if "record" in top and top["record"] != "all":
        record = reader.string_list(top, "record", "")
        if record is None:
            record = []
    onode = reader.mapping(top["output"], "output", top.line_of("output"), optional=("dir", "format")) \
        if "output" in top else None
    formats = reader.string_list(onode, "format", "output") or ["csv"]
    for fmt in formats:
        if fmt not in FORMATS:
            reader.add_at("output.format", f"unknown format '{fmt}'; use {' or '.join(FORMATS)}")
    name = reader.string(top, "name", "", default=file.stem)
    description = reader.string(top, "description", "", default="")
    algorithm = reader.string(top, "algorithm", "", default="gauss-seidel", choices=("gauss-seidel", "jacobi"))
    on_nan = reader.string(top, "on_nan", "", default="fail", choices=("fail", "warn"))
    output_dir = reader.string(onode, "dir", "output")
    metrics = _metrics(reader, top)
    limits = read_limits(reader, top)
    loops = _loops(reader, top)
    return RunSpec(
        file=file, text=text, name=name, description=description, time=TimeSpec(start, stop, step),
        algorithm=algorithm, on_nan=on_nan, participants=tuple(participants),
        connections=tuple(connections), record=None if record is None else tuple(record),
        output_dir=output_dir, formats=tuple(formats), lines=reader.lines,
        problems=tuple(reader.problems), broken=frozenset(broken), metrics=metrics, limits=limits,
        loops=loops)


def _loops(reader: DocumentReader, top: LineDict) -> LoopSpec:
    """``loops: iterate`` or ``loops: {policy: iterate, break: [a.y -> b.u], tolerance: 1e-10,
    max_iterations: 50}``."""
    if "loops" not in top:
        return LoopSpec()
    node = top["loops"]
    if isinstance(node, str):
        node = LineDict({"policy": node})
        node.line, node.key_lines = top.line_of("loops"), {"policy": top.line_of("loops")}
    node = reader.mapping(node, "loops", top.line_of("loops"), required=("policy",),
                          optional=("break", "tolerance", "max_iterations"))
    if node is None:
        return LoopSpec()
    policy = reader.string(node, "policy", "loops", choices=("error", "delay", "iterate")) or "error"
    breaks = reader.string_list(node, "break", "loops") or []
    tolerance = reader.number(node, "tolerance", "loops", default=1e-10, positive=True)
    limit = reader.get(node, "max_iterations", "loops", (int,), "an integer >= 1", default=50)
    if not (isinstance(limit, int) and 1 <= limit <= 10_000):
        reader.add("loops.max_iterations", node.line_of("max_iterations"), f"must be in [1, 10000], got {limit!r}")
        limit = 50
    if tolerance is None or not (math.isfinite(tolerance) and tolerance > 0):
        tolerance = 1e-10
    return LoopSpec(policy, tuple(" -> ".join(part.strip() for part in b.split("->")) for b in breaks),
                    float(tolerance), int(limit))


def read_limits(reader: DocumentReader, top: LineDict) -> Limits:
    """``timeout: 60`` (the whole run, seconds) or ``timeout: {run: 60, call: 5}`` (``call``: any
    one call into a participant), and ``confirm_large: true``; shared by run files and suites."""
    run_timeout = call_timeout = None
    node = top.get("timeout")
    if isinstance(node, dict):
        tnode = reader.mapping(node, "timeout", top.line_of("timeout"), optional=("run", "call"))
        run_timeout = reader.number(tnode, "run", "timeout", positive=True)
        call_timeout = reader.number(tnode, "call", "timeout", positive=True)
    elif "timeout" in top:
        run_timeout = reader.number(top, "timeout", "", positive=True)
    for key, value in (("timeout.run" if isinstance(node, dict) else "timeout", run_timeout),
                       ("timeout.call", call_timeout)):
        if value is not None and not math.isfinite(value):
            reader.add(key, top.line_of("timeout"), f"must be a finite number of seconds, got {value}")
    confirm = reader.boolean(top, "confirm_large", "", default=False)
    return Limits(run_timeout if run_timeout and math.isfinite(run_timeout) else None,
                  call_timeout if call_timeout and math.isfinite(call_timeout) else None, bool(confirm))


def load_run(path: Path | str) -> RunSpec:
    """Read, parse and structurally validate a run file."""
    path = Path(path)
    text = read_text_bounded(path)
    return parse_run(parse_yaml(text, str(path)), path, text)


def parse_run_text(text: str, file: Path | str) -> RunSpec:
    """Like :func:`load_run` for YAML text; ``file`` sets the base folder and the messages' name."""
    return parse_run(parse_yaml(text, str(file)), Path(file), text)
