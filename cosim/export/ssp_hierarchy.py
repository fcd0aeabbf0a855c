"""Nested systems in an exported SSD: participants named ``sub.inner.c`` (as the SSP reader names the
components of nested systems) go back into nested ``ssd:System`` elements.

The SSD is first written flat (one component per participant, named by its whole name); this
module then moves each component ``a.b.c`` into system ``b`` inside system ``a`` (named ``c``
there) and routes every connection through the systems' connectors: up from the source through an
output connector of each system it leaves, down to the target through an input connector of each
system it enters, the connection's transformation on the last hop. A connector is named
``<component>_<connector>`` after the value it carries (numbered if that name is taken) and
typed as its source. The top-level inputs of an imported system (the outputs of its source
participant) become input connectors of the top-level system, and its recorded aliases output
connectors, so the archive imports back as the system it came from.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping

from cosim.ssp.xml import NS, tag

_ORDER = ("Connectors", "ParameterBindings", "Elements", "Connections")


def _child(system, local: str):
    """The child ``ssd:<local>`` of a system element, created in schema order if missing."""
    found = system.find(tag("ssd", local))
    if found is not None:
        return found
    from lxml import etree

    element = etree.Element(tag("ssd", local))
    position = _ORDER.index(local)
    for later in _ORDER[position + 1:]:
        anchor = system.find(tag("ssd", later))
        if anchor is not None:
            anchor.addprevious(element)
            return element
    system.append(element)
    return element


class _Tree:
    def __init__(self, root):
        self.root = root
        self.systems = {(): root}
        self.names: dict[tuple, set[str]] = {(): set()}
        self.routes: dict[tuple, str] = {}  # (system path, source, connector) -> connector name there

    def system(self, path: tuple):
        if path in self.systems:
            return self.systems[path]
        from lxml import etree

        parent = self.system(path[:-1])
        element = etree.SubElement(_child(parent, "Elements"), tag("ssd", "System"), name=path[-1])
        self.systems[path] = element
        self.names[path] = set()
        return element

    def connector(self, path: tuple, name: str, kind: str, type_element) -> str:
        from lxml import etree

        taken = self.names.setdefault(path, set())
        base, n = name, 1
        while name in taken:
            n += 1
            name = f"{base}_{n}"
        taken.add(name)
        connector = etree.SubElement(_child(self.system(path), "Connectors"), tag("ssd", "Connector"),
                                     name=name, kind=kind)
        if type_element is not None:
            connector.append(copy.deepcopy(type_element))
        return name

    def connect(self, path: tuple, start: tuple[str | None, str], end: tuple[str | None, str], template=None):
        from lxml import etree

        attributes = {}
        if start[0]:
            attributes["startElement"] = start[0]
        attributes["startConnector"] = start[1]
        if end[0]:
            attributes["endElement"] = end[0]
        attributes["endConnector"] = end[1]
        connection = etree.SubElement(_child(self.system(path), "Connections"), tag("ssd", "Connection"), attributes)
        if template is not None:
            if template.get("suppressUnitConversion"):
                connection.set("suppressUnitConversion", template.get("suppressUnitConversion"))
            for item in template:
                connection.append(copy.deepcopy(item))


def _split(name: str) -> tuple[tuple, str]:
    parts = name.split(".")
    return tuple(parts[:-1]), parts[-1]


def nest(root, inputs: Mapping[str, tuple[str, str | None]], aliases: Mapping[str, str], input_source: str | None) -> None:
    """Restructure the SSD ``root`` element (module docstring). ``inputs`` maps the top-level input
    connectors to (type, unit); ``input_source`` is the participant that gave them."""
    top = root.find(tag("ssd", "System"))
    tree = _Tree(top)
    components = {c.get("name"): c for c in top.iter(tag("ssd", "Component"))}
    from lxml import etree

    types = {}
    for name, component in components.items():
        for connector in component.iter(tag("ssd", "Connector")):
            kids = [k for k in connector if isinstance(k.tag, str) and etree.QName(k).namespace == NS["ssc"]]
            types[(name, connector.get("name"))] = kids[0] if kids else None

    for name, (type_name, unit) in inputs.items():
        element = etree.Element(tag("ssc", type_name))
        if unit:
            element.set("unit", unit)
        tree.names[()].add(name)
        connector = etree.SubElement(_child(top, "Connectors"), tag("ssd", "Connector"), name=name, kind="input")
        connector.append(element)
        types[(input_source, name)] = element
    # Move the components of nested systems.
    for name, component in components.items():
        path, local = _split(name)
        if path:
            tree.system(path)
            _child(tree.system(path), "Elements").append(component)
            component.set("name", local)
    # Route the connections.
    connections = top.find(tag("ssd", "Connections"))
    originals = list(connections) if connections is not None else []
    for connection in originals:
        connections.remove(connection)
        source = (connection.get("startElement"), connection.get("startConnector"))
        target = (connection.get("endElement"), connection.get("endConnector"))
        _route(tree, source, target, connection, types, input_source)
    for column, signal in aliases.items():
        participant, _, variable = signal.rpartition(".")
        while participant not in components and "." in participant:  # structured variable names
            participant, _, rest = participant.rpartition(".")
            variable = f"{rest}.{variable}"
        own = column.split(".", 1)[1]
        tree.names[()].add(own)
        connector = etree.SubElement(_child(top, "Connectors"), tag("ssd", "Connector"), name=own, kind="output")
        if types.get((participant, variable)) is not None:
            connector.append(copy.deepcopy(types[(participant, variable)]))
        _route(tree, (participant, variable), (None, own), None, types, input_source)


def _route(tree: _Tree, source: tuple, target: tuple, template, types, input_source) -> None:
    """One flat connection, through the systems' connectors."""
    if source[0] == input_source:
        src_path, current = (), (None, source[1])
    else:
        src_path, local = _split(source[0])
        current = (local, source[1])
    if target[0] is None:
        dst_path, final = (), (None, target[1])
    else:
        dst_path, local = _split(target[0])
        final = (local, target[1])
    common = 0
    while common < min(len(src_path), len(dst_path)) and src_path[common] == dst_path[common]:
        common += 1
    type_element = types.get(source)
    carried = f"{(source[0] or '').split('.')[-1]}_{source[1]}"
    for depth in range(len(src_path), common, -1):  # up: out of each system the source is in
        path = src_path[:depth]
        key = ("up", path, source)
        if key not in tree.routes:
            tree.routes[key] = tree.connector(path, carried, "output", type_element)
            tree.connect(path, current, (None, tree.routes[key]))
        current = (path[-1], tree.routes[key])
    for depth in range(common + 1, len(dst_path) + 1):  # down: into each system the target is in
        path = dst_path[:depth]
        key = ("down", path, source)
        if key not in tree.routes:
            tree.routes[key] = tree.connector(path, carried, "input", type_element)
            tree.connect(path[:-1], current, (path[-1], tree.routes[key]))
        current = (None, tree.routes[key])
    tree.connect(dst_path, current, final, template)
