"""Read an SSP archive's ``SystemStructure.ssd`` written by any tool into an :class:`ImportedSystem`.

The archive is unpacked with :func:`cosim.participants.fmu_archive.safe_extract` (no entry may leave its
folder) and ``SystemStructure.ssd`` is read with a safe XML parser (:mod:`cosim.ssp.xml`). The
reader walks *every* element and attribute and sorts it into one of three bins:

* **supported** and turned into cosim's run model (one FMU participant per ``ssd:Component``,
  connections, parameters, units, the default experiment);
* **ignored on purpose**, and logged by name: graphical information (``ssd:ElementGeometry``,
  ``ssd:ConnectorGeometry``, ``ssd:ConnectionGeometry``, ``ssd:SystemGeometry``,
  ``ssd:GraphicalElements``), descriptive attributes (``description``, ``id``, generation
  metadata), annotations of types cosim does not know (SSP requires tools to ignore those);
* **unsupported**: everything else (signal dictionaries, components that are not FMUs (nested
  SSP packages, SSD references), proxy URIs as sources, parameter connections, unknown elements and
  attributes). Each is a :class:`cosim.errors.Problem` naming the element, its line and file; all
  are reported together as one :class:`cosim.errors.ConfigError`.

Nested systems and the connectors of systems are flattened (:mod:`cosim.ssp.systems`);
parameter bindings and mappings are read by :mod:`cosim.ssp.ssv`. The input may be an ``.ssp``
archive, an unpacked folder or a bare ``.ssd`` (:func:`cosim.ssp.archive.open_source`).

Semantics implemented (SSP 1.0, section numbers of the standard's XSD documentation):

* ``ssd:Connection``: start/end do not imply direction; the output (or the parameter source)
  drives the input. ``target = factor * convert(source) + offset`` where ``convert`` is the unit
  conversion between the two connectors' units (``ssd:Units`` definitions, falling back to
  cosim's table :data:`cosim.ssp.units.KNOWN`), skipped with ``suppressUnitConversion="true"``;
  ``factor``/``offset`` come from an optional ``ssc:LinearTransformation``.
* ``ssd:ParameterBinding`` (components and systems): an ``ssv:ParameterSet`` from ``source``
  (relative to the SSD) or inline in ``ssd:ParameterValues``, through an optional
  ``ssd:ParameterMapping``; ``prefix`` is stripped from parameter names; each value must have the
  FMU variable's type. Bindings of one element apply in document order (later values win); a
  system's bindings name ``element.variable`` paths relative to it and override the bindings of
  the elements inside it (the outer level wins).
* Connections may carry ``ssc:LinearTransformation`` or a Boolean / Integer / Enumeration
  mapping transformation (a value map; values it does not list pass unchanged).
* ``ssd:DefaultExperiment``: ``startTime``, ``stopTime``; the communication step from cosim's
  annotation (``urn:cosim``, ``cosim:Experiment step=...``), else libcosim's
  (``com.opensimulationplatform``, ``osp:FixedStepAlgorithm baseStepSize=...``), else the
  caller's ``step``. ``osp:StepSizeHint`` on a component sets its step (multi-rate).
"""


from __future__ import annotations

import logging
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any
from urllib.parse import unquote

from cosim.description.run import NAME_PATTERN, ConnectionSpec
from cosim.errors import ConfigError, FMUError, Problem, did_you_mean
from cosim.master.connections import normalise_unit, split_signal
from cosim.participants.fmu_archive import read_fmu_info
from cosim.ssp.archive import open_source
from cosim.ssp.document import (
    FMU_TYPES,
    GRAPHICAL,
    Component,
    Connector,
    ElementReader,
    ImportedSystem,
    label,
    read_units,
    same_unit,
    xs_bool,
    xs_float,
)
from cosim.ssp.ssv import apply_values, read_binding
from cosim.ssp.systems import RawConnection, SystemNode, flatten
from cosim.ssp.transforms import MAPPINGS, Transform, read_transformation
from cosim.ssp.units import KNOWN, UnitDef, conversion
from cosim.ssp.xml import parse, qname

log = logging.getLogger("cosim.ssp")


def read_ssp(ssp: Path | str, prefix: str = "", overrides: Mapping[str, Any] | None = None,
             path_prefix: str = "") -> ImportedSystem:
    """Read the SSP archive ``ssp``; problems are collected in ``ImportedSystem.problems``.

    ``prefix`` is put before every component name to form the participant names;
    ``overrides`` maps ``component.variable`` to values that replace the parameter bindings'.
    """
    ssp = Path(ssp)
    root_dir, ssd_path, confinement, where = open_source(ssp)
    reader = ElementReader(ssp, where)
    reader.confinement = confinement
    text = ssd_path.read_text(encoding="utf-8", errors="replace")
    try:
        tree = parse(ssd_path)
    except Exception as exc:  # noqa: BLE001 - lxml.etree.XMLSyntaxError and OSError
        raise ConfigError([Problem(reader.where, getattr(exc, "lineno", None), "", f"not well-formed XML: {exc}")]) from None
    root = tree.getroot()
    name = root.get("name")
    if not name or not NAME_PATTERN.match(name):
        # The name becomes the default results folder (out/<name>): never a path from the archive.
        if name:
            reader.ignored.append(f"SystemStructureDescription: name {name!r} is not a plain name "
                                  f"(letters, digits, _); the run is named after the file, '{ssp.stem}'")
        name = ssp.stem
    system = ImportedSystem(ssp, text, name, 0.0, None, None, None, None, {}, [], {},
                            reader.problems, reader.ignored, ssd_label=where)
    if qname(root) != "ssd:SystemStructureDescription":
        reader.problem(root, "", f"the root element is {qname(root)}, expected ssd:SystemStructureDescription")
        return system
    _schema_notes(ssd_path, reader)
    version = root.get("version", "")
    if version not in ("1.0", "2.0"):
        reader.problem(root, "", f"SSP version '{version}' is not supported (1.0 and 2.0 are)")
    reader.attributes(root, "", ("version", "name"))
    units = dict(KNOWN)
    file_units: dict[str, UnitDef] = {}
    system_element = None
    for child in root:
        name = qname(child)
        if name == "ssd:System":
            system_element = child
        elif name == "ssd:Units":
            file_units = read_units(child, reader, "Units")
        elif name == "ssd:DefaultExperiment":
            _read_experiment(child, reader, system)
        elif name == "ssd:Annotations":
            reader.annotations(child, "SystemStructureDescription")
        elif name == "ssd:MetaData" or name == "ssc:MetaData":
            reader.ignore(child, "", "metadata")
        elif name == "ssd:Enumerations":
            reader.enumerations.update(_read_enumerations(child, reader))
        else:
            reader.unsupported(child, "", "only ssd:System, ssd:Units, ssd:DefaultExperiment and "
                                          "ssd:Annotations are read at the top level")
    units.update(file_units)
    if system_element is None:
        reader.problem(root, "", "no ssd:System element")
        return system
    top = _read_system(system_element, reader, root_dir, ssd_path.parent, prefix, "", units, path_prefix)
    _to_imported(top, system, reader, units, prefix)
    _apply_overrides(system, overrides or {}, reader)
    for note in reader.ignored:
        log.info("%s: ignored %s", ssp.name, note)
    return system


def _schema_notes(ssd_path: Path, reader: ElementReader) -> None:
    """Schema violations are logged, not fatal: the semantic reader names what matters."""
    try:
        from cosim.ssp.schema import schema_problems

        for problem in schema_problems(ssd_path, "ssd"):
            log.warning("%s: does not validate against the SSP schema: %s", reader.where, problem)
    except Exception as exc:  # noqa: BLE001 - a missing schema must not stop a run
        log.debug("schema check skipped: %s", exc)


def _read_experiment(element, reader: ElementReader, system: ImportedSystem) -> None:
    path = "DefaultExperiment"
    reader.attributes(element, path, ("startTime", "stopTime"))
    try:
        system.start = xs_float(element.get("startTime", "0"))
        if element.get("stopTime") is not None:
            system.stop = xs_float(element.get("stopTime"))
    except ValueError as exc:
        reader.problem(element, path, f"invalid time: {exc}")
    osp_step = cosim_step = None
    osp_algorithm = False

    def handle(annotation, kind) -> bool:
        nonlocal osp_step, cosim_step, osp_algorithm
        for item in annotation:
            name = qname(item)
            if kind == "com.opensimulationplatform" and name == "osp:Algorithm":
                for algorithm in item:
                    if qname(algorithm) == "osp:FixedStepAlgorithm" and algorithm.get("baseStepSize"):
                        osp_algorithm = True
                        try:
                            osp_step = xs_float(algorithm.get("baseStepSize"))
                        except ValueError as exc:
                            reader.problem(algorithm, path, f"invalid baseStepSize: {exc}")
                    else:
                        reader.unsupported(algorithm, path, "cosim runs a fixed-step algorithm only")
            elif kind == "urn:cosim" and name == "cosim:Experiment":
                try:
                    cosim_step = xs_float(item.get("step")) if item.get("step") else None
                except ValueError as exc:
                    reader.problem(item, path, f"invalid step: {exc}")
                system.algorithm = item.get("algorithm") or None
                system.on_nan = item.get("on_nan") or None
            else:
                reader.ignored.append(f"{path}: {name} in annotation '{kind}'")
        return True

    for child in element:
        if qname(child) == "ssd:Annotations":
            reader.annotations(child, path, handle)
        else:
            reader.unsupported(child, path)
    system.step = cosim_step if cosim_step is not None else osp_step
    if system.algorithm is None and osp_algorithm:
        # libcosim's (OSP's) fixed-step algorithm: every participant steps from the values at t_k
        system.algorithm = "jacobi"


def _plain(name: str) -> str:
    """A participant-name part: the name with anything but letters, digits and _ replaced."""
    clean = re.sub(r"[^A-Za-z0-9_]", "_", name)
    return clean if NAME_PATTERN.match(clean) else "_" + clean


def _read_enumerations(element, reader: ElementReader) -> dict[str, list[str]]:
    """``ssd:Enumerations``: enumeration name -> item names (the values are the FMUs')."""
    result = {}
    for enumeration in element:
        path = f"Enumerations/{label(enumeration)}"
        if qname(enumeration) != "ssc:Enumeration":
            reader.unsupported(enumeration, path, "expected ssc:Enumeration")
            continue
        items = [item.get("name", "") for item in enumeration if qname(item) == "ssc:Item"]
        result[enumeration.get("name", "")] = items
    return result


def _read_system(element, reader: ElementReader, root_dir: Path, ssd_dir: Path, prefix: str, hierarchy: str,
                 units: dict[str, UnitDef], path_prefix: str) -> SystemNode:
    """One ``ssd:System`` and everything inside it; ``hierarchy`` is its participant-name prefix."""
    name = element.get("name") or ""
    spath = f"{path_prefix}{label(element)}"
    reader.attributes(element, spath, ("name",))
    node = SystemNode(name if not hierarchy else name, spath, hierarchy, element.sourceline)
    connections_element = None
    for child in element:
        cname = qname(child)
        if cname == "ssd:Elements":
            inner = f"{spath}/Elements/" if hierarchy else path_prefix  # the top level's elements: short paths
            for item in child:
                _read_element(item, node, reader, root_dir, ssd_dir, prefix, units, inner)
        elif cname == "ssd:Connections":
            connections_element = child
        elif cname == "ssd:Connectors":
            for connector in child:
                _read_system_connector(connector, node, reader)
        elif cname == "ssd:ParameterBindings":
            for binding in child:
                read_binding(binding, reader, node, root_dir, ssd_dir, units)
        elif cname == "ssd:SignalDictionaries":
            reader.unsupported(child, spath, "signal dictionaries")
        elif cname == "ssd:Annotations":
            reader.annotations(child, spath)
        elif cname in GRAPHICAL:
            reader.ignore(child, spath, "graphical information")
        else:
            reader.unsupported(child, spath)
    if connections_element is not None:
        for item in connections_element:
            if not isinstance(item.tag, str):  # an entity reference in the content
                reader.unsupported(item, f"{spath}/Connections")
        for connection in (c for c in connections_element if isinstance(c.tag, str)):
            raw = _read_connection(connection, reader, node, spath)
            if raw is not None:
                node.connections.append(raw)
    return node


def _read_element(item, node: SystemNode, reader: ElementReader, root_dir: Path, ssd_dir: Path, prefix: str,
                  units: dict[str, UnitDef], path_prefix: str) -> None:
    kind = qname(item)
    if kind == "ssd:Component":
        component = _read_component(item, reader, root_dir, ssd_dir, prefix + node.prefix, node.prefix, units,
                                    path_prefix)
        if component is None:
            return
        taken = {c.participant for c in node.components.values()} | {_plain(s) for s in node.systems}
        if component.participant in taken or component.name in node.components:
            reader.problem(item, component.path, f"two elements map to participant '{component.participant}'")
            return
        node.components[component.name] = component
    elif kind == "ssd:System":
        name = item.get("name") or ""
        if not name.strip():
            reader.problem(item, f"{path_prefix}ssd:System", "a nested system has no name")
            return
        if name in node.systems or name in node.components:
            reader.problem(item, f"{path_prefix}{label(item)}", f"two elements are named '{name}'")
            return
        node.systems[name] = _read_system(item, reader, root_dir, ssd_dir, prefix, f"{node.prefix}{_plain(name)}.",
                                          units, path_prefix)
    else:
        reader.unsupported(item, f"{path_prefix}{label(item)}",
                           "only ssd:Component and ssd:System elements are supported")


_IMPLEMENTATIONS = {"any": None, "CoSimulation": "co-simulation", "ModelExchange": "model-exchange"}


def _read_component(element, reader: ElementReader, root_dir: Path, ssd_dir: Path, prefix: str, hierarchy: str,
                    units: dict[str, UnitDef], path_prefix: str) -> Component | None:
    name = element.get("name") or ""
    cpath = f"{path_prefix}Component[{name}]"
    reader.attributes(element, cpath, ("name", "type", "source", "implementation"))
    ctype = element.get("type", FMU_TYPES[0])
    bad = False
    if not name.strip():
        reader.problem(element, cpath, "component has no name (the 'name' attribute is required: "
                                       "connections refer to components by name)")
        bad = True
    if ctype not in FMU_TYPES:
        reader.problem(element, cpath, f"component type '{ctype}' is not supported by cosim (only FMUs: "
                                       f"{FMU_TYPES[0]}); nested SSP packages and SSD references must be "
                                       f"written as nested ssd:System elements")
        bad = True
    implementation = element.get("implementation", "any")
    if implementation not in _IMPLEMENTATIONS:
        reader.problem(element, cpath, f"implementation '{implementation}' is not an SSP implementation "
                                       f"(any, CoSimulation, ModelExchange; ScheduledExecution is not supported)")
        bad = True
    participant = prefix + (name if NAME_PATTERN.match(name) else _plain(name))
    if not NAME_PATTERN.match(name) and name:
        reader.ignored.append(f"{cpath}: component name '{name}' is used as participant '{participant}'")
    source = element.get("source")
    fmu = None
    info = None
    if not source:
        reader.problem(element, cpath, "component has no 'source' attribute")
        bad = True
    elif re.match(r"^[A-Za-z][A-Za-z0-9+.-]*:", source) and not source.startswith("file:"):
        reader.problem(element, cpath, f"source '{source}' is a URI; cosim runs FMUs from files only")
        bad = True
    else:
        relative = unquote(source.removeprefix("file:"))  # a URI reference: %20 is a space
        fmu = (ssd_dir / relative).resolve()
        confinement = reader.confinement
        if confinement is not None and not fmu.is_relative_to(confinement.resolve()):
            reader.problem(element, cpath, f"source '{source}' points outside the archive")
            bad = True
        elif not fmu.is_file():
            available = sorted(str(p.relative_to(root_dir)) for p in root_dir.rglob("*.fmu"))
            reader.problem(element, cpath, f"FMU resource '{source}' is missing from {reader.ssp.name} "
                                           f"(FMUs in it: {', '.join(available) or 'none'})")
            bad = True
        elif not bad:
            try:
                info = read_fmu_info(fmu)
            except FMUError as exc:
                reader.problem(element, cpath, f"FMU '{source}': {exc}")
                bad = True
    component = Component(name, participant, fmu, info, {}, {}, None, element.sourceline, cpath,
                          _IMPLEMENTATIONS.get(implementation), hierarchy + name)
    for child in element:
        cname = qname(child)
        if cname == "ssd:Connectors":
            for connector in child:
                _read_connector(connector, reader, component, units)
        elif cname == "ssd:ParameterBindings":
            for binding in child:
                read_binding(binding, reader, component, root_dir, ssd_dir, units)
        elif cname == "ssd:Annotations":
            def hint(annotation, kind, component=component) -> bool:
                for item in annotation:
                    if kind == "com.opensimulationplatform" and qname(item) == "osp:StepSizeHint":
                        try:
                            component.step = xs_float(item.get("value"))
                        except ValueError as exc:
                            reader.problem(item, cpath, f"invalid osp:StepSizeHint: {exc}")
                    else:
                        reader.ignored.append(f"{cpath}: {qname(item)} in annotation '{kind}'")
                return True

            reader.annotations(child, cpath, hint)
        elif cname in GRAPHICAL:
            reader.ignore(child, cpath, "graphical information")
        else:
            reader.unsupported(child, cpath)
    if bad:
        reader.failed.add(name)
        return None
    return component


_CONNECTOR_TYPES = ("ssc:Real", "ssc:Integer", "ssc:Boolean", "ssc:String", "ssc:Enumeration", "ssc:Binary")


def _connector_type(element, reader: ElementReader, path: str) -> tuple[str | None, str | None, str | None, bool]:
    """(type, unit, enumeration name, ok) of a connector's type element."""
    ctype = unit = enumeration = None
    for child in element:
        cname = qname(child)
        if cname in _CONNECTOR_TYPES:
            ctype = cname[4:]
            allowed = {"Real": ("unit",), "Enumeration": ("name",)}.get(ctype, ())
            reader.attributes(child, path, allowed)
            unit = child.get("unit")
            enumeration = child.get("name") if ctype == "Enumeration" else None
        elif cname == "ssd:Annotations":
            reader.annotations(child, path)
        elif cname in GRAPHICAL:
            reader.ignore(child, path, "graphical information")
        else:
            reader.unsupported(child, path)
            return None, None, None, False
    return ctype, unit, enumeration, True


_KINDS = ("input", "output", "parameter", "calculatedParameter", "inout")


def _read_system_connector(element, node: SystemNode, reader: ElementReader) -> None:
    name = element.get("name") or ""
    path = f"{node.path}/Connector[{name}]"
    if qname(element) != "ssd:Connector":
        reader.unsupported(element, path, "expected ssd:Connector")
        return
    reader.attributes(element, path, ("name", "kind"))
    kind = element.get("kind", "")
    if kind not in _KINDS or kind == "inout" or kind == "calculatedParameter":
        reader.problem(element, path, f"connector kind '{kind}' of a system is not supported (input, output, "
                                      f"parameter are)")
        return
    ctype, unit, enumeration, ok = _connector_type(element, reader, path)
    if ok:
        node.connectors[name] = Connector(name, kind, ctype, unit, element.sourceline, enumeration)


def _read_connector(element, reader: ElementReader, component: Component, units: dict[str, UnitDef]) -> None:
    name = element.get("name") or ""
    path = f"{component.path}/Connector[{name}]"
    if qname(element) != "ssd:Connector":
        reader.unsupported(element, path, "expected ssd:Connector")
        return
    reader.attributes(element, path, ("name", "kind"))
    kind = element.get("kind", "")
    if kind not in _KINDS:
        reader.problem(element, path, f"connector kind '{kind}' is not an SSP connector kind")
        return
    ctype, unit, enumeration, ok = _connector_type(element, reader, path)
    if not ok:
        return
    info = component.info
    if info is not None:
        variable = info.variables.get(name)
        if variable is None:
            hint = did_you_mean(name, list(info.variables))
            reader.problem(element, path, f"connector '{name}' of component '{component.name}': the FMU "
                                          f"{info.path.name} has no variable '{name}'{hint}")
            return
        expected = {"input": ("input",), "output": ("output",), "parameter": ("parameter",),
                    "calculatedParameter": ("calculatedParameter",), "inout": ()}[kind]
        if variable.causality not in expected:
            reader.problem(element, path, f"connector '{name}' has kind '{kind}' but the FMU variable is "
                                          f"{variable.causality}" + (" (inout connectors are not supported)"
                                                                     if kind == "inout" else ""))
            return
        if ctype is not None and ctype != variable.type:
            reader.problem(element, path, f"connector '{name}' is ssc:{ctype} but the FMU variable is "
                                          f"{variable.type}")
            return
        ctype = ctype or variable.type
        if unit and variable.unit and unit != variable.unit and not same_unit(unit, variable.unit, units):
            reader.problem(element, path, f"connector '{name}' declares unit [{unit}] but the FMU variable "
                                          f"has [{variable.unit}]; cosim does not convert between a "
                                          f"connector and its own FMU variable")
            return
        unit = unit or variable.unit or None
    component.connectors[name] = Connector(name, kind, ctype, unit, element.sourceline, enumeration)


def _read_connection(element, reader: ElementReader, node: SystemNode, spath: str) -> RawConnection | None:
    start = (element.get("startElement") or None, element.get("startConnector", ""))
    end = (element.get("endElement") or None, element.get("endConnector", ""))
    label_ = f"{start[0] or ''}.{start[1]} -> {end[0] or ''}.{end[1]}"
    path = f"{spath}/Connection[{label_}]" if node.prefix else f"Connection[{label_}]"
    if qname(element) != "ssd:Connection":
        reader.unsupported(element, path, "expected ssd:Connection")
        return None
    reader.attributes(element, path, ("startElement", "startConnector", "endElement", "endConnector",
                                      "suppressUnitConversion"))
    transform = Transform()
    for child in element:
        cname = qname(child)
        if cname == "ssc:LinearTransformation" or cname in MAPPINGS:
            read = read_transformation(child, reader, path)
            if read is None:
                return None
            transform = read
        elif cname == "ssd:Annotations":
            reader.annotations(child, path)
        elif cname in GRAPHICAL:
            reader.ignore(child, path, "graphical information")
        else:
            reader.unsupported(child, path)
            return None
    try:
        suppress = xs_bool(element.get("suppressUnitConversion", "false"))
    except ValueError as exc:
        reader.problem(element, path, f"suppressUnitConversion: {exc}")
        return None
    for side, (owner, _) in (("start", start), ("end", end)):
        if owner is not None and owner not in node.components and owner not in node.systems:
            if owner not in reader.failed:
                names = [*node.components, *node.systems]
                reader.problem(element, path, f"{side}Element '{owner}' is not an element of the system"
                                              f"{did_you_mean(owner, names)} (elements: {', '.join(names)})")
            return None
    if suppress:
        transform = Transform(transform.factor, transform.offset, transform.mapping, transform.mapping_kind, True)
    return RawConnection(start, end, transform, suppress, element.sourceline, path)


def _unit_transform(units: dict[str, UnitDef]):
    """The conversion between the units of a connection's two connectors (a Transform), or a
    problem; identity when the file suppresses it or a side has no unit."""
    def convert(source: Connector, sink: Connector, suppress: bool):
        if source.type and sink.type and source.type != sink.type:
            return f"type mismatch: {source.name} is {source.type} but {sink.name} is {sink.type}"
        if sink.kind == "parameter" and source.kind == "calculatedParameter":
            return "parameter connections (calculatedParameter -> parameter) are not supported by cosim"
        differ = bool(source.unit and sink.unit and normalise_unit(source.unit) != normalise_unit(sink.unit))
        if suppress or not source.unit or not sink.unit or same_unit(source.unit, sink.unit, units):
            return Transform(decided=suppress or differ)
        a, b = units.get(source.unit), units.get(sink.unit)
        converted = conversion(a, b) if a and b else None
        if converted is None:
            missing = [u for u, d in ((source.unit, a), (sink.unit, b)) if d is None]
            why = f"unit(s) {', '.join(missing)} not defined in ssd:Units" if missing else "their base units differ"
            return (f"cannot convert [{source.unit}] to [{sink.unit}]: {why} (add a LinearTransformation with "
                    f"suppressUnitConversion=\"true\")")
        return Transform(converted[0], converted[1], decided=True)
    return convert


def _to_imported(top: SystemNode, system: ImportedSystem, reader: ElementReader, units: dict[str, UnitDef],
                 prefix: str) -> None:
    """Flatten ``top`` into ``system``: components, connections, top-level inputs and outputs."""
    root_name = _plain(top.name or system.name)
    top.name = root_name
    flat = flatten(top, reader.where, _unit_transform(units))
    reader.problems.extend(flat.problems)
    for component in flat.components:
        system.components[component.key] = component
        system.lines[component.path] = component.line
    by_participant = {c.participant: c for c in flat.components}
    system.source_participant = prefix + root_name
    for source, target, transform, path, line in flat.connections:
        mapping = _mapping_values(transform, source, target, by_participant, reader, path, line)
        if mapping is None:
            continue
        if source.startswith(f"{root_name}."):
            source = prefix + source
        system.connections.append(ConnectionSpec(path, source, target, transform.factor, transform.offset, None,
                                                 explicit=transform.decided, mapping=mapping))
        system.lines[path] = line
    system.inputs.update(flat.inputs)
    system.aliases.extend((prefix + column, signal) for column, signal in flat.aliases)
    apply_values(top, reader, units, system)


def _mapping_values(transform: Transform, source: str, target: str, components: dict[str, Component],
                    reader: ElementReader, path: str, line) -> tuple | None:
    """The value pairs of a mapping (an enumeration map's item names as the two FMUs' values)."""
    if transform.mapping_kind != "Enumeration":
        return transform.mapping
    ends = []
    for signal in (source, target):
        participant, variable = split_signal(signal, list(components))
        component = components.get(participant)
        mv = component.info.model_variables.get(variable) if component is not None and component.info else None
        items = component.info.enumerations.get(mv.declared_type or "", {}) if mv is not None else {}
        ends.append(items)
    pairs = []
    for a, b in transform.mapping:
        if a not in ends[0] or b not in ends[1]:
            reader.problems.append(Problem(reader.where, line, path, f"enumeration map entry {a} -> {b}: the items "
                                                                     f"of {source} are {', '.join(ends[0])}, those of "
                                                                     f"{target} are {', '.join(ends[1])}"))
            return None
        pairs.append((ends[0][a], ends[1][b]))
    return tuple(pairs)


def _apply_overrides(system: ImportedSystem, overrides: Mapping[str, Any], reader: ElementReader) -> None:
    for key, value in overrides.items():
        name, variable = split_signal(str(key), list(system.components))
        dot = "." if variable else ""
        component = system.components.get(name)
        if not dot or component is None:
            hint = did_you_mean(name, list(system.components))
            reader.problems.append(Problem("parameters", None, str(key),
                                           f"expected component.variable with a component of {system.file.name}"
                                           f"{hint} (components: {', '.join(system.components)})"))
            continue
        component.parameters[variable] = value
