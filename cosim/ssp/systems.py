"""Nested SSP systems, flattened: participants with hierarchical names, connections resolved
through the systems' connectors.

An ``ssd:System`` may hold components and other systems, and has connectors of its own. Inside a
system, a connection joins two *ports*: a connector of an element (a component, or a subsystem's
connector seen from outside) or a connector of the system itself (``startElement`` /
``endElement`` missing or empty). Data flows from a *source* port to a *sink* port:

===========================  =====================  ==========================
port                         source                 sink
===========================  =====================  ==========================
component connector          output                 input, parameter
subsystem connector          output                 input, parameter
the system's own connector   input, parameter       output
===========================  =====================  ==========================

A system connector is a junction: the flat connection of each component input follows the
chain of drivers back through the system connectors of every level to a component output (the
transformations along the chain compose: linear maps multiply, value maps chain). The chain may
end at an *input of the top-level system*: such inputs become the outputs of a source
participant named after the top-level system, holding the value its parameter bindings give
(else 0, noted in run.json). An *output of the top-level system* is recorded under
``<system>.<connector>`` as an alias of the component output that drives it.

Participant names: the components of the top-level system keep their names; a component ``c``
of a nested system ``sub`` becomes ``sub.c`` (``sub.inner.c`` two levels down).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from cosim.errors import Problem
from cosim.ssp.document import Component, Connector
from cosim.ssp.transforms import Transform

SOURCE_KINDS_OF_ELEMENTS = ("output", "calculatedParameter")
SOURCE_KINDS_OF_SYSTEM = ("input", "parameter")


@dataclass
class RawConnection:
    """An ``ssd:Connection`` of one system: ``start`` / ``end`` are (element or None, connector)."""

    start: tuple[str | None, str]
    end: tuple[str | None, str]
    transform: Transform
    suppress: bool
    line: int | None
    path: str


@dataclass
class SystemNode:
    """One ``ssd:System``: its connectors, elements, connections and parameter values.

    ``prefix`` is the hierarchical participant-name prefix of its components (``""`` for the
    top-level system, ``"sub."`` one level down); ``values`` are the parameter values its own
    bindings give, by name relative to it (``c.k``, ``inner.c.k``, or a connector of its own).
    """

    name: str
    path: str
    prefix: str
    line: int | None
    connectors: dict[str, Connector] = field(default_factory=dict)
    components: dict[str, Component] = field(default_factory=dict)
    systems: dict[str, SystemNode] = field(default_factory=dict)
    connections: list[RawConnection] = field(default_factory=list)
    values: list[tuple[str, Any, int | None, str]] = field(default_factory=list)  # (name, value, line, where)


@dataclass
class Flat:
    """A flattened system: every component, the resolved connections (source participant.variable,
    target, transform), the top-level inputs and their values, the output aliases, and problems."""

    components: list[Component] = field(default_factory=list)
    connections: list[tuple[str, str, Transform, str, int | None]] = field(default_factory=list)
    inputs: dict[str, tuple[Connector, Any]] = field(default_factory=dict)
    aliases: list[tuple[str, str]] = field(default_factory=list)
    problems: list[Problem] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


def _known(name: str, connectors) -> str:
    from cosim.errors import did_you_mean

    return f"{did_you_mean(name, list(connectors))} (its connectors: {', '.join(connectors) or 'none'})"


# A port, canonically: ("component", id(component), connector) or ("system", id(system), connector)
Port = tuple[str, int, str]


class _Flattener:
    def __init__(self, root: SystemNode, where: str, unit_transform):
        self.root = root
        self.where = where
        self.unit_transform = unit_transform  # (source Connector, sink Connector, suppress) -> Transform | str
        self.flat = Flat()
        self.driver: dict[Port, tuple[Port, Transform, RawConnection]] = {}
        self.owner: dict[int, Any] = {}  # id -> component or system
        self.connector_of: dict[Port, Connector] = {}

    def problem(self, line, path: str, message: str) -> None:
        self.flat.problems.append(Problem(self.where, line, path, message))

    # -- collect ---------------------------------------------------------------------------------

    def collect(self, system: SystemNode) -> None:
        self.owner[id(system)] = system
        for name, connector in system.connectors.items():
            self.connector_of[("system", id(system), name)] = connector
        for component in system.components.values():
            self.owner[id(component)] = component
            self.flat.components.append(component)
            for name, connector in component.connectors.items():
                self.connector_of[("component", id(component), name)] = connector
        for sub in system.systems.values():
            self.collect(sub)
        for connection in system.connections:
            self._add(system, connection)

    def _end(self, system: SystemNode, element: str | None, connector: str, connection: RawConnection,
             side: str) -> tuple[Port, str] | None:
        """(port, "source" | "sink") of one end of a connection of ``system``."""
        if not element:
            c = system.connectors.get(connector)
            if c is None:
                self.problem(connection.line, connection.path, f"{side}Connector '{connector}' is not a connector of "
                                                               f"system '{system.name}'{_known(connector, system.connectors)}")
                return None
            return ("system", id(system), connector), "source" if c.kind in SOURCE_KINDS_OF_SYSTEM else "sink"
        if element in system.components:
            component = system.components[element]
            c = component.connectors.get(connector)
            if c is None:
                self.problem(connection.line, connection.path, f"{side}Connector '{connector}' is not a connector of "
                                                               f"component '{element}'"
                                                               f"{_known(connector, component.connectors)}")
                return None
            return ("component", id(component), connector), "source" if c.kind in SOURCE_KINDS_OF_ELEMENTS else "sink"
        if element in system.systems:
            sub = system.systems[element]
            c = sub.connectors.get(connector)
            if c is None:
                self.problem(connection.line, connection.path, f"{side}Connector '{connector}' is not a connector of "
                                                               f"system '{element}'{_known(connector, sub.connectors)}")
                return None
            return ("system", id(sub), connector), "source" if c.kind in SOURCE_KINDS_OF_ELEMENTS else "sink"
        return None  # an element with a problem of its own, or unknown (reported by the reader)

    def _add(self, system: SystemNode, connection: RawConnection) -> None:
        ends = [self._end(system, *connection.start, connection, "start"),
                self._end(system, *connection.end, connection, "end")]
        if None in ends:
            return
        (a, role_a), (b, role_b) = ends
        if {role_a, role_b} != {"source", "sink"}:
            kinds = [self.connector_of[p].kind for p in (a, b)]
            self.problem(connection.line, connection.path, f"cannot connect a '{kinds[0]}' to a '{kinds[1]}' "
                                                           f"connector here: one end must give the value, the other "
                                                           f"take it")
            return
        source, sink = (a, b) if role_a == "source" else (b, a)
        kind = connection.transform.mapping_kind
        if kind is not None:
            types = {self.connector_of[p].type for p in (source, sink)} - {None}
            if types - {kind}:
                self.problem(connection.line, connection.path, f"a value mapping connects Boolean, Integer or "
                                                               f"Enumeration variables; this {kind} mapping joins "
                                                               f"{' and '.join(sorted(types))} connectors")
                return
        converted = self.unit_transform(self.connector_of[source], self.connector_of[sink], connection.suppress)
        if isinstance(converted, str):
            self.problem(connection.line, connection.path, converted)
            return
        if sink in self.driver:
            self.problem(connection.line, connection.path, f"{self._name(sink)} is already driven by "
                                                           f"{self.driver[sink][2].path}; an input takes one driver")
            return
        self.driver[sink] = (source, converted.then(connection.transform), connection)

    # -- resolve ---------------------------------------------------------------------------------

    def _name(self, port: Port) -> str:
        kind, owner, connector = port
        thing = self.owner[owner]
        if kind == "component":
            return f"{thing.participant}.{connector}"
        return f"{thing.prefix}{connector}" if thing is not self.root else f"{self.root.name}.{connector}"

    def _origin(self, sink: Port) -> tuple[Port, Transform, RawConnection] | None:
        """The component output (or top-level input) that finally drives ``sink``."""
        source, transform, connection = self.driver[sink]
        seen = {sink}
        while source[0] == "system" and not (source[1] == id(self.root)
                                            and self.connector_of[source].kind in SOURCE_KINDS_OF_SYSTEM):
            if source in seen or source not in self.driver:
                if source not in seen:
                    system = self.owner[source[1]]
                    self.problem(connection.line, connection.path, f"connector '{source[2]}' of system "
                                                                   f"'{system.name}' is connected to nothing that "
                                                                   f"gives it a value")
                return None
            seen.add(source)
            source, before, connection = self.driver[source]
            transform = before.then(transform)
        return source, transform, connection

    def resolve(self) -> Flat:
        self.collect(self.root)
        for name, connector in self.root.connectors.items():
            if connector.kind == "output" and ("system", id(self.root), name) not in self.driver:
                self.problem(connector.line, self.root.path, f"output '{name}' of system '{self.root.name}' is "
                                                             f"driven by nothing (connect an element's output to it)")
        for sink in list(self.driver):
            kind, owner, connector = sink
            is_root_output = kind == "system" and owner == id(self.root)
            if kind != "component" and not is_root_output:
                continue  # a junction; its consumers pull through it
            origin = self._origin(sink)
            if origin is None:
                continue
            source, transform, connection = origin
            if is_root_output:
                if source[0] != "component":
                    continue
                if transform.factor != 1.0 or transform.offset != 0.0 or transform.mapping:
                    self.problem(connection.line, connection.path, f"output '{connector}' of system '{self.root.name}' "
                                                                   f"is recorded as it is: a transformation on its "
                                                                   f"way out is not supported")
                    continue
                self.flat.aliases.append((f"{self.root.name}.{connector}", self._name(source)))
                continue
            if source[0] == "system":  # a top-level input
                self.flat.inputs.setdefault(source[2], (self.connector_of[source], None))
            self.flat.connections.append((self._name(source), self._name(sink), transform, connection.path,
                                          connection.line))
        return self.flat


def flatten(root: SystemNode, where: str, unit_transform) -> Flat:
    """``root`` flattened (module docstring); ``unit_transform(source, sink, suppress)`` gives the
    :class:`Transform` of a unit conversion between two connectors, or a problem message."""
    return _Flattener(root, where, unit_transform).resolve()
