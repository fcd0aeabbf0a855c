"""What an SSD says, in cosim's terms, and the reader that collects its problems.

:class:`ImportedSystem` (components, connectors, connections, experiment) is what
:mod:`cosim.ssp.ssd` fills in and :mod:`cosim.ssp.run_description` turns into a run
description. :class:`ElementReader` collects every problem with the element, its line and the
file, and every element ignored on purpose; ``xs_float``/``xs_bool`` read XML Schema literals.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cosim.description.run import ConnectionSpec
from cosim.errors import Problem
from cosim.master.connections import normalise_unit
from cosim.participants.fmu_archive import FMUInfo
from cosim.ssp.units import BASE, UnitDef, conversion
from cosim.ssp.xml import qname

SSD_FILE = "SystemStructure.ssd"
FMU_TYPES = ("application/x-fmu-sharedlibrary",)
GRAPHICAL = {"ssd:ElementGeometry", "ssd:ConnectorGeometry", "ssd:ConnectionGeometry", "ssd:SystemGeometry",
             "ssd:GraphicalElements"}
DESCRIPTIVE = {"description", "id", "generationTool", "generationDateAndTime", "author", "fileversion",
               "copyright", "license"}
KNOWN_ANNOTATIONS = ("com.opensimulationplatform", "urn:cosim")
SSV_TYPES = {"Real": ("Real",), "Integer": ("Integer", "Enumeration"), "Boolean": ("Boolean",),
             "String": ("String",), "Enumeration": ("Enumeration", "Integer"), "Binary": ("Binary",)}


# ------------------------------------------------------------------------------------------------
# The imported system


@dataclass
class Connector:
    name: str
    kind: str
    type: str | None  # Real | Integer | Boolean | String | Enumeration | Binary, None: not declared
    unit: str | None
    line: int | None
    enumeration: str | None = None  # the ssd:Enumerations name of an Enumeration connector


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
    interface: str | None = None  # co-simulation | model-exchange (implementation=), None: the default
    key: str = ""  # the hierarchical name inside the SSD (sub.c), for bindings and overrides
    bound_by: dict = field(default_factory=dict)  # variable -> (the parameter set that bound it, line, name)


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
    components: dict[str, Component]  # by hierarchical name in the SSD (sub.c)
    connections: list[ConnectionSpec]
    lines: dict[str, int | None]
    problems: list[Problem]
    ignored: list[str] = field(default_factory=list)
    inputs: dict[str, tuple[Connector, Any]] = field(default_factory=dict)  # top-level inputs and values
    aliases: list[tuple[str, str]] = field(default_factory=list)  # top-level outputs (column, signal)
    notes: list[str] = field(default_factory=list)
    source_participant: str = ""  # the participant of the top-level inputs
    ssd_label: str = ""  # the SSD in messages: x.ssp!SystemStructure.ssd, or the file


class ElementReader:
    """Collects problems and notes while walking the SSD; problems name element, line and file."""

    def __init__(self, ssp: Path, where: str):
        self.ssp = ssp
        self.where = where  # file label inside the archive, e.g. "x.ssp!SystemStructure.ssd"
        self.problems: list[Problem] = []
        self.ignored: list[str] = []
        self.failed: set[str] = set()  # components with a problem of their own
        self.confinement: Path | None = None  # sources must stay inside this folder (an archive's)
        self.enumerations: dict[str, list[str]] = {}  # ssd:Enumerations: name -> item names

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


def label(element, attribute: str = "name") -> str:
    value = element.get(attribute)
    return f"{qname(element)}[{value}]" if value is not None else qname(element)


def xs_float(text: str | None, infinite: bool = False) -> float:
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


def xs_bool(text: str) -> bool:
    value = text.strip()
    if value in ("true", "1"):
        return True
    if value in ("false", "0"):
        return False
    raise ValueError(f"{text!r} is not an XML boolean (true, false, 1, 0)")


def read_units(element, reader: ElementReader, path: str, where: str | None = None) -> dict[str, UnitDef]:
    result: dict[str, UnitDef] = {}
    for unit in element:
        upath = f"{path}/{label(unit)}"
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
            factor = xs_float(attrib.get("factor", "1"))
            offset = xs_float(attrib.get("offset", "0"))
        except ValueError as exc:
            reader.problem(base[0], upath, f"invalid ssc:BaseUnit: {exc}", where)
            continue
        if factor == 0:
            reader.problem(base[0], upath, "ssc:BaseUnit factor must not be 0", where)
            continue
        result[unit.get("name")] = UnitDef(unit.get("name"), exponents, factor, offset)
    return result


def same_unit(a: str, b: str, units: dict[str, UnitDef]) -> bool:
    if normalise_unit(a) == normalise_unit(b):
        return True
    ua, ub = units.get(a), units.get(b)
    return ua is not None and ub is not None and conversion(ua, ub) == (1.0, 0.0)
