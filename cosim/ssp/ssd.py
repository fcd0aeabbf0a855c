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
* **unsupported**: everything else (nested systems, system connectors, signal dictionaries,
  parameter mappings, non-FMU components, Model Exchange implementation, enumeration or binary
  types, boolean/integer/enumeration mapping transformations, system-level parameter bindings,
  unknown elements and attributes). Each is a :class:`cosim.errors.Problem` naming the element,
  its line and file; all are reported together as one :class:`cosim.errors.ConfigError`.

Semantics implemented (SSP 1.0, section numbers of the standard's XSD documentation):

* ``ssd:Connection``: start/end do not imply direction; the output (or the parameter source)
  drives the input. ``target = factor * convert(source) + offset`` where ``convert`` is the unit
  conversion between the two connectors' units (``ssd:Units`` definitions, falling back to
  cosim's table :data:`cosim.ssp.units.KNOWN`), skipped with ``suppressUnitConversion="true"``;
  ``factor``/``offset`` come from an optional ``ssc:LinearTransformation``.
* ``ssd:ParameterBinding``: an ``ssv:ParameterSet`` from ``source`` (relative to the SSD) or
  inline in ``ssd:ParameterValues``; ``prefix`` is stripped from parameter names; each value
  must have the FMU variable's type (ssv:Real for Real, ssv:Integer for Integer, ...). Bindings
  apply in document order, later values win.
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
from cosim.master.connections import normalise_unit
from cosim.participants.fmu_archive import read_fmu_info
from cosim.ssp.archive import SSD_FILE, extract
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
from cosim.ssp.ssv import read_binding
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
    root_dir = extract(ssp)
    ssd_path = root_dir / SSD_FILE
    reader = ElementReader(ssp, f"{ssp}!{SSD_FILE}")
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
                            reader.problems, reader.ignored)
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
        elif name == "ssd:Enumerations" and len(child) == 0:
            continue
        else:
            reader.unsupported(child, "", "only ssd:System, ssd:Units, ssd:DefaultExperiment and "
                                          "ssd:Annotations are read at the top level")
    units.update(file_units)
    if system_element is None:
        reader.problem(root, "", "no ssd:System element")
        return system
    _read_system(system_element, reader, system, root_dir, ssd_path.parent, prefix, units, path_prefix)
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


def _read_system(element, reader: ElementReader, system: ImportedSystem, root_dir: Path, ssd_dir: Path,
                 prefix: str, units: dict[str, UnitDef], path_prefix: str) -> None:
    spath = label(element)
    reader.attributes(element, spath, ("name",))
    connections_element = None
    for child in element:
        name = qname(child)
        if name == "ssd:Elements":
            for item in child:
                if qname(item) == "ssd:Component":
                    component = _read_component(item, reader, root_dir, ssd_dir, prefix, units, path_prefix)
                    if component is not None:
                        if component.participant in {c.participant for c in system.components.values()}:
                            reader.problem(item, component.path, f"two components map to participant "
                                                                 f"'{component.participant}'")
                            continue
                        system.components[component.name] = component
                        system.lines[component.path] = component.line
                elif qname(item) == "ssd:System":
                    reader.unsupported(item, f"{spath}/Elements/{label(item)}",
                                       "nested systems (flatten the system first)")
                else:
                    reader.unsupported(item, f"{spath}/Elements/{label(item)}",
                                       "only ssd:Component elements are supported")
        elif name == "ssd:Connections":
            connections_element = child
        elif name == "ssd:Connectors":
            if len(child):
                reader.unsupported(child, spath, "connectors of the system itself (system inputs/outputs); "
                                                 "cosim runs closed systems")
        elif name == "ssd:ParameterBindings":
            reader.unsupported(child, spath, "parameter bindings on the system; bind parameters on the "
                                             "components")
        elif name == "ssd:SignalDictionaries":
            reader.unsupported(child, spath, "signal dictionaries")
        elif name == "ssd:Annotations":
            reader.annotations(child, spath)
        elif name in GRAPHICAL:
            reader.ignore(child, spath, "graphical information")
        else:
            reader.unsupported(child, spath)
    if connections_element is not None:
        for node in connections_element:
            if not isinstance(node.tag, str):  # an entity reference in the content
                reader.unsupported(node, f"{spath}/Connections")
        for index, connection in enumerate(c for c in connections_element if isinstance(c.tag, str)):
            _read_connection(connection, index, reader, system, units, path_prefix)


def _read_component(element, reader: ElementReader, root_dir: Path, ssd_dir: Path, prefix: str,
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
                                       f"{FMU_TYPES[0]}); nested SSP packages and SSDs must be flattened")
        bad = True
    implementation = element.get("implementation", "any")
    if implementation not in ("any", "CoSimulation"):
        reader.problem(element, cpath, f"implementation '{implementation}' is not supported by cosim "
                                       f"(Co-Simulation FMUs only)")
        bad = True
    participant = prefix + name
    if not NAME_PATTERN.match(participant):
        clean = re.sub(r"[^A-Za-z0-9_]", "_", participant)
        clean = clean if NAME_PATTERN.match(clean) else "_" + clean
        reader.ignored.append(f"{cpath}: component name '{name}' is used as participant '{clean}'")
        participant = clean
    source = element.get("source")
    fmu = None
    info = None
    if not source:
        reader.problem(element, cpath, "component has no 'source' attribute")
        bad = True
    elif re.match(r"^[A-Za-z][A-Za-z0-9+.-]*:", source) and not source.startswith("file:"):
        reader.problem(element, cpath, f"source '{source}' is a URI; cosim runs FMUs inside the archive only")
        bad = True
    else:
        relative = unquote(source.removeprefix("file:"))  # a URI reference: %20 is a space
        fmu = (ssd_dir / relative).resolve()
        if not fmu.is_relative_to(root_dir.resolve()):
            reader.problem(element, cpath, f"source '{source}' points outside the archive")
            bad = True
        elif not fmu.is_file():
            available = sorted(str(p.relative_to(root_dir)) for p in root_dir.rglob("*.fmu"))
            reader.problem(element, cpath, f"FMU resource '{source}' is missing from {reader.ssp.name} "
                                           f"(FMUs in the archive: {', '.join(available) or 'none'})")
            bad = True
        elif not bad:
            try:
                info = read_fmu_info(fmu)
            except FMUError as exc:
                reader.problem(element, cpath, f"FMU '{source}': {exc}")
                bad = True
    component = Component(name, participant, fmu, info, {}, {}, None, element.sourceline, cpath)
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


def _read_connector(element, reader: ElementReader, component: Component, units: dict[str, UnitDef]) -> None:
    name = element.get("name") or ""
    path = f"{component.path}/Connector[{name}]"
    if qname(element) != "ssd:Connector":
        reader.unsupported(element, path, "expected ssd:Connector")
        return
    reader.attributes(element, path, ("name", "kind"))
    kind = element.get("kind", "")
    if kind not in ("input", "output", "parameter", "calculatedParameter", "inout"):
        reader.problem(element, path, f"connector kind '{kind}' is not an SSP connector kind")
        return
    ctype = unit = None
    for child in element:
        cname = qname(child)
        if cname in ("ssc:Real", "ssc:Integer", "ssc:Boolean", "ssc:String"):
            ctype = cname[4:]
            reader.attributes(child, path, ("unit",) if ctype == "Real" else ())
            unit = child.get("unit")
        elif cname in ("ssc:Enumeration", "ssc:Binary"):
            reader.unsupported(child, path, "enumeration and binary connectors")
            return
        elif cname == "ssd:Annotations":
            reader.annotations(child, path)
        elif cname in GRAPHICAL:
            reader.ignore(child, path, "graphical information")
        else:
            reader.unsupported(child, path)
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
    component.connectors[name] = Connector(name, kind, ctype, unit, element.sourceline)


def _read_connection(element, index: int, reader: ElementReader, system: ImportedSystem,
                     units: dict[str, UnitDef], path_prefix: str) -> None:
    label = (f"{element.get('startElement', '')}.{element.get('startConnector', '')} -> "
             f"{element.get('endElement', '')}.{element.get('endConnector', '')}")
    path = f"{path_prefix}Connection[{label}]"
    if qname(element) != "ssd:Connection":
        reader.unsupported(element, path, "expected ssd:Connection")
        return
    reader.attributes(element, path, ("startElement", "startConnector", "endElement", "endConnector",
                                      "suppressUnitConversion"))
    factor, offset = 1.0, 0.0
    transformed = False
    for child in element:
        cname = qname(child)
        if cname == "ssc:LinearTransformation":
            transformed = True
            reader.attributes(child, path, ("factor", "offset"))
            try:
                factor = xs_float(child.get("factor", "1"))
                offset = xs_float(child.get("offset", "0"))
            except ValueError as exc:
                reader.problem(child, path, f"invalid ssc:LinearTransformation: {exc}")
                return
        elif cname in ("ssc:BooleanMappingTransformation", "ssc:IntegerMappingTransformation",
                       "ssc:EnumerationMappingTransformation"):
            reader.unsupported(child, path, "only ssc:LinearTransformation is")
            return
        elif cname == "ssd:Annotations":
            reader.annotations(child, path)
        elif cname in GRAPHICAL:
            reader.ignore(child, path, "graphical information")
        else:
            reader.unsupported(child, path)
            return
    try:
        suppress = xs_bool(element.get("suppressUnitConversion", "false"))
    except ValueError as exc:
        reader.problem(element, path, f"suppressUnitConversion: {exc}")
        return
    ends = []
    for side in ("start", "end"):
        owner, connector = element.get(f"{side}Element"), element.get(f"{side}Connector")
        if owner is None:
            reader.problem(element, path, f"{side}Connector '{connector}' is a connector of the system itself; "
                                          f"cosim runs closed systems (connect components only)")
            return
        component = system.components.get(owner)
        if component is None:
            if owner not in reader.failed:
                names = [c for c in system.components]
                hint = did_you_mean(owner, names)
                reader.problem(element, path, f"{side}Element '{owner}' is not a component of the system{hint} "
                                              f"(components: {', '.join(names)})")
            return
        if connector not in component.connectors:
            known = list(component.connectors)
            hint = did_you_mean(connector or "", known)
            reader.problem(element, path, f"{side}Connector '{connector}' is not a connector of component "
                                          f"'{owner}'{hint} (its connectors: {', '.join(known) or 'none'})")
            return
        ends.append((component, component.connectors[connector]))
    (a, ca), (b, cb) = ends
    drives = {("output", "input"), ("calculatedParameter", "parameter"), ("calculatedParameter", "input")}
    if (cb.kind, ca.kind) in drives:
        (a, ca), (b, cb) = (b, cb), (a, ca)
    elif (ca.kind, cb.kind) not in drives:
        reader.problem(element, path, f"cannot connect a '{ca.kind}' connector to a '{cb.kind}' connector "
                                      f"(one must be an output and the other an input)")
        return
    if cb.kind == "parameter":
        reader.problem(element, path, "parameter connections (calculatedParameter -> parameter) are not "
                                      "supported by cosim")
        return
    if ca.type and cb.type and ca.type != cb.type:
        reader.problem(element, path, f"type mismatch: {a.name}.{ca.name} is {ca.type} but {b.name}.{cb.name} "
                                      f"is {cb.type}")
        return
    scale, shift = 1.0, 0.0
    units_differ = bool(ca.unit and cb.unit and normalise_unit(ca.unit) != normalise_unit(cb.unit))
    if not suppress and ca.unit and cb.unit and not same_unit(ca.unit, cb.unit, units):
        source, target = units.get(ca.unit), units.get(cb.unit)
        converted = conversion(source, target) if source and target else None
        if converted is None:
            missing = [u for u, d in ((ca.unit, source), (cb.unit, target)) if d is None]
            why = (f"unit(s) {', '.join(missing)} not defined in ssd:Units" if missing else
                   "their base units differ")
            reader.problem(element, path, f"cannot convert [{ca.unit}] to [{cb.unit}]: {why} (add a "
                                          f"LinearTransformation with suppressUnitConversion=\"true\")")
            return
        scale, shift = converted
    if (scale, shift) == (1.0, 0.0):
        scale, shift = factor, offset
    elif (factor, offset) != (1.0, 0.0):
        scale, shift = factor * scale, factor * shift + offset
    cpath = path
    # The reader has decided the conversion (the file's suppressUnitConversion or transformation,
    # or a conversion between the units' definitions, identity for Nm and N.m): a declared
    # conversion for cosim's connection check, which would otherwise compare the unit names.
    decided = suppress or transformed or units_differ
    system.connections.append(ConnectionSpec(cpath, f"{a.participant}.{ca.name}", f"{b.participant}.{cb.name}",
                                             scale, shift, None, explicit=decided))
    system.lines[cpath] = element.sourceline


def _apply_overrides(system: ImportedSystem, overrides: Mapping[str, Any], reader: ElementReader) -> None:
    for key, value in overrides.items():
        name, dot, variable = str(key).partition(".")
        component = system.components.get(name)
        if not dot or component is None:
            hint = did_you_mean(name, list(system.components))
            reader.problems.append(Problem("parameters", None, str(key),
                                           f"expected component.variable with a component of {system.file.name}"
                                           f"{hint} (components: {', '.join(system.components)})"))
            continue
        component.parameters[variable] = value
