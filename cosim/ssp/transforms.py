"""What a connection (or a parameter mapping entry) does to a value: SSP's transformations.

``ssc:LinearTransformation`` (``factor * x + offset``) and the value maps
``ssc:BooleanMappingTransformation``, ``ssc:IntegerMappingTransformation`` and
``ssc:EnumerationMappingTransformation`` (``ssc:MapEntry source target``; values a map does not
list pass unchanged), as one :class:`Transform` that composes along a chain of connections.
"""

from __future__ import annotations

from dataclasses import dataclass

from cosim.ssp.document import ElementReader, xs_bool, xs_float
from cosim.ssp.xml import qname


@dataclass
class Transform:
    """What one connection does to a value: ``factor * x + offset`` (after the unit conversion),
    or a value map (SSP's Boolean / Integer / Enumeration mapping transformations)."""

    factor: float = 1.0
    offset: float = 0.0
    mapping: tuple = ()  # ((source, target), ...): values, or item names for an enumeration map
    mapping_kind: str | None = None  # Boolean | Integer | Enumeration
    decided: bool = False  # the reader decided the conversion (a transformation, suppressUnitConversion, units)

    def then(self, other: Transform) -> Transform:
        """This transform, followed by ``other``."""
        mapping = self.mapping
        if other.mapping:
            first = dict(self.mapping) if self.mapping else {}
            second = dict(other.mapping)
            keys = list(first) + [k for k in second if k not in first]
            mapping = tuple((k, second.get(first.get(k, k), first.get(k, k))) for k in keys)
        return Transform(other.factor * self.factor, other.factor * self.offset + other.offset, mapping,
                         other.mapping_kind or self.mapping_kind, self.decided or other.decided)



MAPPINGS = {"ssc:BooleanMappingTransformation": "Boolean", "ssc:IntegerMappingTransformation": "Integer",
             "ssc:EnumerationMappingTransformation": "Enumeration"}


def read_transformation(child, reader: ElementReader, path: str, where: str | None = None) -> Transform | None:
    """An ``ssc:LinearTransformation`` or mapping transformation as a :class:`Transform`."""
    cname = qname(child)
    if cname == "ssc:LinearTransformation":
        reader.attributes(child, path, ("factor", "offset"), where)
        try:
            return Transform(xs_float(child.get("factor", "1")), xs_float(child.get("offset", "0")), decided=True)
        except ValueError as exc:
            reader.problem(child, path, f"invalid ssc:LinearTransformation: {exc}", where)
            return None
    kind = MAPPINGS[cname]
    pairs = []
    for entry in child:
        if qname(entry) != "ssc:MapEntry":
            if qname(entry) != "ssc:Annotations":
                reader.unsupported(entry, path, "expected ssc:MapEntry", where)
            continue
        reader.attributes(entry, path, ("source", "target"), where)
        raw = (entry.get("source"), entry.get("target"))
        try:
            if kind == "Boolean":
                pairs.append(tuple(xs_bool(v or "") for v in raw))
            elif kind == "Integer":
                pairs.append(tuple(int((v or "").strip()) for v in raw))
            else:
                if None in raw:
                    raise ValueError("a map entry needs source and target item names")
                pairs.append(raw)
        except ValueError as exc:
            reader.problem(entry, path, f"invalid ssc:MapEntry of {cname}: {exc}", where)
            return None
    return Transform(mapping=tuple(pairs), mapping_kind=kind, decided=True)


