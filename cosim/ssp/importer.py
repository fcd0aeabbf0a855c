"""Run an SSP archive written by any tool: ``cosim run SYSTEM.ssp`` and ``ssp:`` participants.

The archive is unpacked with :func:`cosim.fmu_archive.safe_extract` (no entry may leave its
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

import atexit
import logging
import math
import re
import shutil
import tempfile
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any
from urllib.parse import unquote

from cosim.connections import normalise_unit
from cosim.errors import ConfigError, FMUError, Problem, did_you_mean
from cosim.fmu_archive import FMUInfo, read_fmu_info, safe_extract
from cosim.scenario.schema import NAME_PATTERN, ConnectionSpec, ParticipantSpec, RunSpec, TimeSpec
from cosim.ssp.units import BASE, KNOWN, UnitDef, conversion
from cosim.ssp.xml import parse, qname

log = logging.getLogger("cosim.ssp")

SSD_FILE = "SystemStructure.ssd"
FMU_TYPES = ("application/x-fmu-sharedlibrary",)
GRAPHICAL = {"ssd:ElementGeometry", "ssd:ConnectorGeometry", "ssd:ConnectionGeometry", "ssd:SystemGeometry",
             "ssd:GraphicalElements"}
DESCRIPTIVE = {"description", "id", "generationTool", "generationDateAndTime", "author", "fileversion",
               "copyright", "license"}
KNOWN_ANNOTATIONS = ("com.opensimulationplatform", "urn:cosim")
SSV_TYPES = {"Real": ("Real",), "Integer": ("Integer", "Enumeration"), "Boolean": ("Boolean",),
             "String": ("String",)}


# ------------------------------------------------------------------------------------------------
# The imported system


@dataclass
class Connector:
    name: str
    kind: str
    type: str | None  # Real | Integer | Boolean | String, None: not declared
    unit: str | None
    line: int | None


@dataclass
class Component:
    name: str  # as in the SSD
    participant: str  # the cosim participant name
    fmu: Path
    info: FMUInfo | None
    connectors: dict[str, Connector]
    parameters: dict[str, Any]
    step: float | None
    line: int | None
    path: str


@dataclass
class ImportedSystem:
    """What an .ssp file describes, in cosim's terms."""

    file: Path
    ssd_text: str
    name: str
    start: float
    stop: float | None
    step: float | None
    algorithm: str | None
    on_nan: str | None
    components: dict[str, Component]
    connections: list[ConnectionSpec]
    lines: dict[str, int | None]
    problems: list[Problem]
    ignored: list[str] = field(default_factory=list)


class _Reader:
    """Collects problems and notes while walking the SSD; problems name element, line and file."""

    def __init__(self, ssp: Path, where: str):
        self.ssp = ssp
        self.where = where  # file label inside the archive, e.g. "x.ssp!SystemStructure.ssd"
        self.problems: list[Problem] = []
        self.ignored: list[str] = []
        self.failed: set[str] = set()  # components with a problem of their own

    def problem(self, element, path: str, message: str, where: str | None = None) -> None:
        line = getattr(element, "sourceline", None)
        self.problems.append(Problem(where or self.where, line, path, message))

    def unsupported(self, element, path: str, what: str = "", where: str | None = None) -> None:
        name = qname(element)
        self.problem(element, path, f"{name} is not supported by cosim{': ' + what if what else ''}", where)

    def ignore(self, element, path: str, why: str) -> None:
        self.ignored.append(f"{path}: {qname(element)} ({why})")

    def attributes(self, element, path: str, allowed: tuple[str, ...], where: str | None = None) -> None:
        for key in element.attrib:
            local = key.split("}")[-1]
            if key in allowed:
                continue
            if local in DESCRIPTIVE and "}" not in key:
                continue
            self.problem(element, path, f"attribute '{local}' of {qname(element)} is not supported by cosim",
                         where)

    def annotations(self, element, path: str, handler=None) -> None:
        for annotation in element:
            kind = annotation.get("type", "")
            if qname(annotation) != "ssc:Annotation":
                self.unsupported(annotation, path, "expected ssc:Annotation")
                continue
            if handler is not None and kind in KNOWN_ANNOTATIONS and handler(annotation, kind):
                continue
            if kind not in KNOWN_ANNOTATIONS:
                self.ignored.append(f"{path}: annotation of type '{kind}' (unknown to cosim; SSP lets tools "
                                    f"ignore annotations)")


def _label(element, attribute: str = "name") -> str:
    value = element.get(attribute)
    return f"{qname(element)}[{value}]" if value is not None else qname(element)


def _float(text: str | None, infinite: bool = False) -> float:
    """An ``xs:double`` that must be finite (times, factors), or with ``infinite`` may also be
    ``INF`` / ``-INF`` (a parameter value such as an unbounded limit; never NaN)."""
    if text is None:
        raise ValueError("missing")
    value = float(text.strip())
    if infinite and math.isinf(value):
        return value
    if not math.isfinite(value):
        raise ValueError(f"{text!r} is not finite")
    return value


def _bool(text: str) -> bool:
    value = text.strip()
    if value in ("true", "1"):
        return True
    if value in ("false", "0"):
        return False
    raise ValueError(f"{text!r} is not an XML boolean (true, false, 1, 0)")


# ------------------------------------------------------------------------------------------------
# Archive handling

_EXTRACTED: dict[tuple[str, float, int], Path] = {}


def _cleanup(folder: str) -> None:
    shutil.rmtree(folder, ignore_errors=True)


def extract(ssp: Path) -> Path:
    """Unpack ``ssp`` safely into a temporary folder (kept until the process ends; cached)."""
    if not ssp.exists():
        raise ConfigError([Problem(str(ssp), None, "", "SSP file not found")])
    if not zipfile.is_zipfile(ssp):
        raise ConfigError([Problem(str(ssp), None, "", "not an SSP archive (not a zip file)")])
    with zipfile.ZipFile(ssp) as archive:
        if SSD_FILE not in archive.namelist():
            raise ConfigError([Problem(str(ssp), None, "", f"not an SSP archive: no {SSD_FILE} at its top "
                                                           f"(entries: {', '.join(archive.namelist()[:8])})")])
    stat = ssp.stat()
    key = (str(ssp.resolve()), stat.st_mtime, stat.st_size)
    if key not in _EXTRACTED or not _EXTRACTED[key].exists():
        folder = tempfile.mkdtemp(prefix="cosim-ssp-")
        atexit.register(_cleanup, folder)
        _EXTRACTED[key] = safe_extract(ssp, Path(folder), fmu=False)
    return _EXTRACTED[key]


# ------------------------------------------------------------------------------------------------
# Reading


def read_ssp(ssp: Path | str, prefix: str = "", overrides: Mapping[str, Any] | None = None,
             path_prefix: str = "") -> ImportedSystem:
    """Read the SSP archive ``ssp``; problems are collected in ``ImportedSystem.problems``.

    ``prefix`` is put before every component name to form the participant names;
    ``overrides`` maps ``component.variable`` to values that replace the parameter bindings'.
    """
    ssp = Path(ssp)
    root_dir = extract(ssp)
    ssd_path = root_dir / SSD_FILE
    reader = _Reader(ssp, f"{ssp}!{SSD_FILE}")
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
            file_units = _read_units(child, reader, "Units")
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


def _schema_notes(ssd_path: Path, reader: _Reader) -> None:
    """Schema violations are logged, not fatal: the semantic reader names what matters."""
    try:
        from cosim.ssp.schema import schema_problems

        for problem in schema_problems(ssd_path, "ssd"):
            log.warning("%s: does not validate against the SSP schema: %s", reader.where, problem)
    except Exception as exc:  # noqa: BLE001 - a missing schema must not stop a run
        log.debug("schema check skipped: %s", exc)


def _read_units(element, reader: _Reader, path: str, where: str | None = None) -> dict[str, UnitDef]:
    result: dict[str, UnitDef] = {}
    for unit in element:
        upath = f"{path}/{_label(unit)}"
        if qname(unit) != "ssc:Unit":
            reader.unsupported(unit, upath, "expected ssc:Unit", where)
            continue
        reader.attributes(unit, upath, ("name",), where)
        base = [b for b in unit if qname(b) == "ssc:BaseUnit"]
        for other in unit:
            if qname(other) not in ("ssc:BaseUnit", "ssc:Annotations"):
                reader.unsupported(other, upath, "", where)
        if len(base) != 1 or not unit.get("name"):
            reader.problem(unit, upath, "a unit needs a name and one ssc:BaseUnit", where)
            continue
        attrib = base[0].attrib
        reader.attributes(base[0], upath, (*BASE, "factor", "offset"), where)
        try:
            exponents = tuple(int(attrib.get(b, "0")) for b in BASE)
            factor = _float(attrib.get("factor", "1"))
            offset = _float(attrib.get("offset", "0"))
        except ValueError as exc:
            reader.problem(base[0], upath, f"invalid ssc:BaseUnit: {exc}", where)
            continue
        if factor == 0:
            reader.problem(base[0], upath, "ssc:BaseUnit factor must not be 0", where)
            continue
        result[unit.get("name")] = UnitDef(unit.get("name"), exponents, factor, offset)
    return result


def _read_experiment(element, reader: _Reader, system: ImportedSystem) -> None:
    path = "DefaultExperiment"
    reader.attributes(element, path, ("startTime", "stopTime"))
    try:
        system.start = _float(element.get("startTime", "0"))
        if element.get("stopTime") is not None:
            system.stop = _float(element.get("stopTime"))
    except ValueError as exc:
        reader.problem(element, path, f"invalid time: {exc}")
    osp_step = cosim_step = None

    def handle(annotation, kind) -> bool:
        nonlocal osp_step, cosim_step
        for item in annotation:
            name = qname(item)
            if kind == "com.opensimulationplatform" and name == "osp:Algorithm":
                for algorithm in item:
                    if qname(algorithm) == "osp:FixedStepAlgorithm" and algorithm.get("baseStepSize"):
                        try:
                            osp_step = _float(algorithm.get("baseStepSize"))
                        except ValueError as exc:
                            reader.problem(algorithm, path, f"invalid baseStepSize: {exc}")
                    else:
                        reader.unsupported(algorithm, path, "cosim runs a fixed-step algorithm only")
            elif kind == "urn:cosim" and name == "cosim:Experiment":
                try:
                    cosim_step = _float(item.get("step")) if item.get("step") else None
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


def _read_system(element, reader: _Reader, system: ImportedSystem, root_dir: Path, ssd_dir: Path,
                 prefix: str, units: dict[str, UnitDef], path_prefix: str) -> None:
    spath = _label(element)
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
                    reader.unsupported(item, f"{spath}/Elements/{_label(item)}",
                                       "nested systems (flatten the system first)")
                else:
                    reader.unsupported(item, f"{spath}/Elements/{_label(item)}",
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


def _read_component(element, reader: _Reader, root_dir: Path, ssd_dir: Path, prefix: str,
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
                _read_binding(binding, reader, component, root_dir, ssd_dir, units)
        elif cname == "ssd:Annotations":
            def hint(annotation, kind, component=component) -> bool:
                for item in annotation:
                    if kind == "com.opensimulationplatform" and qname(item) == "osp:StepSizeHint":
                        try:
                            component.step = _float(item.get("value"))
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


def _read_connector(element, reader: _Reader, component: Component, units: dict[str, UnitDef]) -> None:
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
        if unit and variable.unit and unit != variable.unit and not _same_unit(unit, variable.unit, units):
            reader.problem(element, path, f"connector '{name}' declares unit [{unit}] but the FMU variable "
                                          f"has [{variable.unit}]; cosim does not convert between a "
                                          f"connector and its own FMU variable")
            return
        unit = unit or variable.unit or None
    component.connectors[name] = Connector(name, kind, ctype, unit, element.sourceline)


def _same_unit(a: str, b: str, units: dict[str, UnitDef]) -> bool:
    if normalise_unit(a) == normalise_unit(b):
        return True
    ua, ub = units.get(a), units.get(b)
    return ua is not None and ub is not None and conversion(ua, ub) == (1.0, 0.0)


def _read_binding(element, reader: _Reader, component: Component, root_dir: Path, ssd_dir: Path,
                  units: dict[str, UnitDef]) -> None:
    path = f"{component.path}/ParameterBinding"
    if qname(element) != "ssd:ParameterBinding":
        reader.unsupported(element, path, "expected ssd:ParameterBinding")
        return
    reader.attributes(element, path, ("source", "type", "sourceBase", "prefix"))
    btype = element.get("type", "application/x-ssp-parameter-set")
    if btype != "application/x-ssp-parameter-set":
        reader.problem(element, path, f"parameter binding type '{btype}' is not supported by cosim (only "
                                      f"application/x-ssp-parameter-set)")
        return
    if element.get("sourceBase", "SSD") != "SSD":
        reader.problem(element, path, f"sourceBase '{element.get('sourceBase')}' is not supported by cosim "
                                      f"(only SSD)")
        return
    prefix = element.get("prefix", "")
    parameter_set = None
    where = reader.where
    for child in element:
        cname = qname(child)
        if cname == "ssd:ParameterValues":
            sets = [c for c in child if qname(c) == "ssv:ParameterSet"]
            if len(sets) != 1:
                reader.problem(child, path, "ssd:ParameterValues needs one ssv:ParameterSet")
                return
            parameter_set = sets[0]
        elif cname == "ssd:ParameterMapping":
            reader.unsupported(child, path, "parameter mappings (.ssm)")
            return
        elif cname == "ssd:Annotations":
            reader.annotations(child, path)
        else:
            reader.unsupported(child, path)
            return
    source = element.get("source")
    if source is not None:
        if parameter_set is not None:
            reader.problem(element, path, "a parameter binding has both a source and inline ParameterValues")
            return
        file = (ssd_dir / source).resolve()
        where = f"{reader.ssp}!{source}"
        if not file.is_relative_to(root_dir.resolve()):
            reader.problem(element, path, f"parameter set source '{source}' points outside the archive")
            return
        if not file.is_file():
            reader.problem(element, path, f"parameter set resource '{source}' of component '{component.name}' "
                                          f"is missing from {reader.ssp.name}")
            return
        try:
            parameter_set = parse(file).getroot()
        except Exception as exc:  # noqa: BLE001 - lxml.etree.XMLSyntaxError
            reader.problem(element, path, f"parameter set '{source}' is not well-formed XML: {exc}")
            return
    if parameter_set is None:
        reader.problem(element, path, "a parameter binding needs a source or inline ssd:ParameterValues")
        return
    _read_parameter_set(parameter_set, reader, component, prefix, units, where)


def _read_parameter_set(element, reader: _Reader, component: Component, prefix: str,
                        units: dict[str, UnitDef], where: str) -> None:
    path = f"{component.path}/{_label(element)}"
    if qname(element) != "ssv:ParameterSet":
        reader.problem(element, path, f"expected ssv:ParameterSet, found {qname(element)}", where)
        return
    reader.attributes(element, path, ("version", "name"), where)
    local_units = dict(units)
    parameters = None
    for child in element:
        cname = qname(child)
        if cname == "ssv:Parameters":
            parameters = child
        elif cname == "ssv:Units":
            local_units.update(_read_units(child, reader, path, where))
        elif cname == "ssv:Annotations":
            reader.annotations(child, path)
        elif cname == "ssv:Enumerations" and len(child) == 0:
            continue
        else:
            reader.unsupported(child, path, "", where)
    for parameter in parameters if parameters is not None else []:
        _read_parameter(parameter, reader, component, prefix, local_units, where, path)


def _read_parameter(element, reader: _Reader, component: Component, prefix: str,
                    units: dict[str, UnitDef], where: str, set_path: str) -> None:
    name = element.get("name") or ""
    path = f"{set_path}/Parameter[{name}]"
    if qname(element) != "ssv:Parameter":
        reader.unsupported(element, path, "expected ssv:Parameter", where)
        return
    reader.attributes(element, path, ("name",), where)
    values = [c for c in element if qname(c) not in ("ssv:Annotations", "ssc:Annotations")]
    if len(values) != 1:
        reader.problem(element, path, "a parameter needs exactly one value element", where)
        return
    value_element = values[0]
    vtype = qname(value_element)
    if vtype not in ("ssv:Real", "ssv:Integer", "ssv:Boolean", "ssv:String"):
        reader.problem(value_element, path, f"parameter '{name}': {vtype} values are not supported by cosim",
                       where)
        return
    vtype = vtype[4:]
    reader.attributes(value_element, path, ("value", "unit") if vtype == "Real" else ("value",), where)
    if prefix:
        if not name.startswith(prefix):
            reader.ignored.append(f"{path}: does not start with the binding's prefix '{prefix}'")
            return
        name = name[len(prefix):]
    raw = value_element.get("value")
    if raw is None:
        reader.problem(value_element, path, f"parameter '{name}' has no value", where)
        return
    info = component.info
    variable = info.variables.get(name) if info is not None else None
    if info is not None and variable is None:
        hint = did_you_mean(name, list(info.variables))
        reader.problem(element, path, f"parameter '{name}': the FMU {info.path.name} of component "
                                      f"'{component.name}' has no variable '{name}'{hint}", where)
        return
    if variable is not None and vtype not in SSV_TYPES.get(variable.type, (variable.type,)):
        reader.problem(value_element, path, f"parameter '{name}' has the wrong type: ssv:{vtype} value "
                                            f"{raw!r} for the FMU's {variable.type} variable '{name}'", where)
        return
    try:
        if vtype == "Real":
            value: Any = _float(raw, infinite=True)
        elif vtype == "Integer":
            value = int(raw.strip())
        elif vtype == "Boolean":
            value = _bool(raw)
        else:
            value = raw
    except ValueError as exc:
        reader.problem(value_element, path, f"parameter '{name}': invalid ssv:{vtype} value {raw!r}: {exc}", where)
        return
    unit = value_element.get("unit")
    if vtype == "Real" and unit and variable is not None and variable.unit and not _same_unit(unit, variable.unit, units):
        source, target = units.get(unit), units.get(variable.unit)
        scale = conversion(source, target) if source and target else None
        if scale is None:
            reader.problem(value_element, path, f"parameter '{name}' is given in [{unit}] but the FMU variable "
                                                f"is in [{variable.unit}], and cosim knows no conversion", where)
            return
        value = scale[0] * value + scale[1]
    component.parameters[name] = value


def _read_connection(element, index: int, reader: _Reader, system: ImportedSystem,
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
                factor = _float(child.get("factor", "1"))
                offset = _float(child.get("offset", "0"))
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
        suppress = _bool(element.get("suppressUnitConversion", "false"))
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
    if not suppress and ca.unit and cb.unit and not _same_unit(ca.unit, cb.unit, units):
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


def _apply_overrides(system: ImportedSystem, overrides: Mapping[str, Any], reader: _Reader) -> None:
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


# ------------------------------------------------------------------------------------------------
# Into cosim's run model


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
