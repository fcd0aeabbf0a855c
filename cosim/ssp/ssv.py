"""Parameter bindings: ``ssd:ParameterBinding`` with an ``ssv:ParameterSet`` from a ``.ssv`` file
(relative to the SSD) or inline in ``ssd:ParameterValues``, through an optional
``ssd:ParameterMapping`` (an ``.ssm`` file or inline ``ssm:ParameterMapping``).

* ``prefix`` is stripped from the parameter names (a name without it is ignored, and logged);
* a mapping entry renames a parameter (``source`` -> ``target``) and may transform its value
  (``ssc:LinearTransformation`` for Real values, Boolean / Integer / Enumeration maps); parameters
  it does not name are bound by their own name;
* on a component, each value must have the FMU variable's type (ssv:Real for Real, ssv:Integer or
  ssv:Enumeration (an item name) for an Enumeration, ...), and one given in another unit than the
  variable's is converted; the bindings of one element apply in document order, later values win,
  but one parameter set gives a variable one value (twice, by any spelling, is refused);
* on a system, a name is a path relative to it: ``element.variable`` (``c.k``, ``inner.c.k``; a
  leading own system name is accepted too, as some tools write it) or a connector of the system
  itself (a top-level input's value). A system's values override those of the elements inside
  it: the outer level wins (:func:`apply_values`).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from cosim.errors import Problem, did_you_mean
from cosim.ssp.document import (
    SSV_TYPES,
    Component,
    ElementReader,
    label,
    read_units,
    same_unit,
    xs_bool,
    xs_float,
)
from cosim.ssp.transforms import read_transformation
from cosim.ssp.units import UnitDef, conversion
from cosim.ssp.xml import parse, qname


@dataclass
class Value:
    """One parameter value of a parameter set, after prefix and mapping."""

    name: str
    type: str  # Real | Integer | Boolean | String | Enumeration
    value: Any
    unit: str | None
    line: int | None
    where: str
    path: str
    raw: str = ""  # the value as written
    set_id: int = 0  # the parameter set it comes from: one set may give a parameter one value


def read_binding(element, reader: ElementReader, owner, root_dir: Path, ssd_dir: Path,
                 units: dict[str, UnitDef]) -> None:
    """Read one ``ssd:ParameterBinding`` of ``owner`` (a Component or a SystemNode)."""
    path = f"{owner.path}/ParameterBinding"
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
    parameter_set, mapping, where = None, {}, reader.where
    for child in element:
        cname = qname(child)
        if cname == "ssd:ParameterValues":
            sets = [c for c in child if qname(c) == "ssv:ParameterSet"]
            if len(sets) != 1:
                reader.problem(child, path, "ssd:ParameterValues needs one ssv:ParameterSet")
                return
            parameter_set = sets[0]
        elif cname == "ssd:ParameterMapping":
            read = _read_mapping(child, reader, path, root_dir, ssd_dir)
            if read is None:
                return
            mapping = read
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
        loaded = _load(source, reader, element, path, ssd_dir, f"parameter set resource '{source}' of "
                                                                 f"'{getattr(owner, 'name', '')}'")
        if loaded is None:
            return
        parameter_set, where = loaded
    if parameter_set is None:
        reader.problem(element, path, "a parameter binding needs a source or inline ssd:ParameterValues")
        return
    values = _read_parameter_set(parameter_set, reader, owner.path, element.get("prefix", ""), units, where,
                                 mapping)
    if isinstance(owner, Component):
        for value in values:
            bind_to_component(value, owner, reader, units, reader.enumerations)
    else:
        owner.values.extend(values)


def _load(source: str, reader: ElementReader, element, path: str, ssd_dir: Path, what: str):
    """The root element of an SSV / SSM file named by ``source``, and its label for messages."""
    file = (ssd_dir / source).resolve()
    if reader.confinement is not None and not file.is_relative_to(reader.confinement.resolve()):
        reader.problem(element, path, f"source '{source}' points outside the archive")
        return None
    if not file.is_file():
        reader.problem(element, path, f"{what} is missing from {reader.ssp.name}")
        return None
    try:
        return parse(file).getroot(), f"{reader.ssp}!{source}"
    except Exception as exc:  # noqa: BLE001 - lxml.etree.XMLSyntaxError
        reader.problem(element, path, f"'{source}' is not well-formed XML: {exc}")
        return None


def _read_mapping(element, reader: ElementReader, path: str, root_dir: Path, ssd_dir: Path) -> dict | None:
    """``ssd:ParameterMapping``: source name -> (target name, Transform or None)."""
    reader.attributes(element, path, ("source", "type", "sourceBase"))
    mapping_element, where = None, reader.where
    if element.get("source"):
        loaded = _load(element.get("source"), reader, element, path, ssd_dir,
                       f"parameter mapping '{element.get('source')}'")
        if loaded is None:
            return None
        mapping_element, where = loaded
    else:
        inline = [c for c in element if qname(c) == "ssm:ParameterMapping"]
        mapping_element = inline[0] if inline else None
    if mapping_element is None or qname(mapping_element) != "ssm:ParameterMapping":
        reader.problem(element, path, "a parameter mapping needs a source (.ssm) or an inline ssm:ParameterMapping")
        return None
    result = {}
    for entry in mapping_element:
        if qname(entry) != "ssm:MappingEntry":
            if qname(entry) not in ("ssm:Annotations", "ssc:Annotations"):
                reader.unsupported(entry, path, "expected ssm:MappingEntry", where)
            continue
        reader.attributes(entry, path, ("source", "target", "suppressUnitConversion"), where)
        transform = None
        for child in entry:
            if qname(child) in ("ssm:Annotations", "ssc:Annotations"):
                continue
            transform = read_transformation(child, reader, path, where)
            if transform is None:
                return None
        if not entry.get("source") or not entry.get("target"):
            reader.problem(entry, path, "a mapping entry needs source and target", where)
            continue
        result[entry.get("source")] = (entry.get("target"), transform)
    return result


def _read_parameter_set(element, reader: ElementReader, owner_path: str, prefix: str, units: dict[str, UnitDef],
                        where: str, mapping: dict) -> list[Value]:
    path = f"{owner_path}/{label(element)}"
    if qname(element) != "ssv:ParameterSet":
        reader.problem(element, path, f"expected ssv:ParameterSet, found {qname(element)}", where)
        return []
    reader.attributes(element, path, ("version", "name"), where)
    parameters = None
    for child in element:
        cname = qname(child)
        if cname == "ssv:Parameters":
            parameters = child
        elif cname == "ssv:Units":
            units.update({k: v for k, v in read_units(child, reader, path, where).items() if k not in units})
        elif cname == "ssv:Annotations":
            reader.annotations(child, path)
        elif cname == "ssv:Enumerations":
            continue  # the items are the FMUs'
        else:
            reader.unsupported(child, path, "", where)
    values, set_id = [], next(_SET_IDS)
    for parameter in parameters if parameters is not None else []:
        value = _read_parameter(parameter, reader, prefix, where, path)
        mapped = _mapped(value, mapping, reader) if value is not None else None
        if mapped is not None:
            mapped.set_id = set_id
            values.append(mapped)
    return values


_SET_IDS = itertools.count(1)


_VALUE_TYPES = ("ssv:Real", "ssv:Integer", "ssv:Boolean", "ssv:String", "ssv:Enumeration")


def _read_parameter(element, reader: ElementReader, prefix: str, where: str, set_path: str) -> Value | None:
    name = element.get("name") or ""
    path = f"{set_path}/Parameter[{name}]"
    if qname(element) != "ssv:Parameter":
        reader.unsupported(element, path, "expected ssv:Parameter", where)
        return None
    reader.attributes(element, path, ("name",), where)
    values = [c for c in element if qname(c) not in ("ssv:Annotations", "ssc:Annotations")]
    if len(values) != 1:
        reader.problem(element, path, "a parameter needs exactly one value element", where)
        return None
    value_element = values[0]
    vtype = qname(value_element)
    if vtype not in _VALUE_TYPES:
        reader.problem(value_element, path, f"parameter '{name}': {vtype} values are not supported by cosim", where)
        return None
    vtype = vtype[4:]
    allowed = {"Real": ("value", "unit"), "Enumeration": ("value", "name")}.get(vtype, ("value",))
    reader.attributes(value_element, path, allowed, where)
    if prefix:
        if not name.startswith(prefix):
            reader.ignored.append(f"{path}: does not start with the binding's prefix '{prefix}'")
            return None
        name = name[len(prefix):]
    raw = value_element.get("value")
    if raw is None:
        reader.problem(value_element, path, f"parameter '{name}' has no value", where)
        return None
    try:
        if vtype == "Real":
            value: Any = _real(raw)
        elif vtype == "Integer":
            value = _integer(raw)
        elif vtype == "Boolean":
            value = xs_bool(raw)
        else:
            value = raw  # String; an Enumeration's item name
    except ValueError as exc:
        reader.problem(value_element, path, f"parameter '{name}': invalid ssv:{vtype} value {_shown(raw)}: {exc}",
                       where)
        return None
    return Value(name, vtype, value, value_element.get("unit"), value_element.sourceline, where, path, raw)


def _real(raw: str) -> float:
    """An ``ssv:Real`` value: an xs:double, ``INF`` / ``-INF`` for an infinite one; a literal too
    large for a double (``1e400``, 401 digits) is refused, not read as an infinity."""
    value = xs_float(raw, infinite=True)
    if math.isinf(value) and raw.strip().lstrip("+-") != "INF":
        raise ValueError("too large for a double (at most about 1.8e308; INF is the infinite value)")
    return value


def _integer(raw: str) -> int:
    """An ``ssv:Integer`` value (its range is the FMU variable's type's, checked when it is bound)."""
    digits = raw.strip().lstrip("+-")
    if len(digits) > 40:  # beyond every integer type (and Python's int() caps its digits)
        raise ValueError(f"{len(digits)} digits are more than any integer type holds")
    return int(raw.strip())


def _shown(raw: str) -> str:
    return repr(raw) if len(raw) <= 40 else repr(f"{raw[:20]}... ({len(raw)} characters)")


def _mapped(value: Value, mapping: dict, reader: ElementReader) -> Value | None:
    """The value after its mapping entry (renamed, transformed), or as it is; None after a problem."""
    if value.name not in mapping:
        return value
    target, transform = mapping[value.name]
    result = replace(value, name=target)
    if transform is None:
        return result
    if transform.mapping:
        table = dict(transform.mapping)
        result.value = table.get(value.value, value.value)
    elif value.type == "Real":
        result.value = transform.factor * value.value + transform.offset
        if math.isinf(result.value) and not math.isinf(value.value):
            reader.problems.append(Problem(value.where, value.line, value.path, f"parameter '{value.name}': the "
                                                                                f"linear transformation of "
                                                                                f"{value.value!r} overflows a double"))
            return None
    else:
        reader.problems.append(Problem(value.where, value.line, value.path, f"a linear transformation of "
                                                                            f"parameter '{value.name}' needs a Real value"))
    return result


def bind_to_component(value: Value, component: Component, reader: ElementReader, units: dict[str, UnitDef],
                      enumerations: dict[str, list[str]]) -> None:
    """Set ``value`` on the component's FMU variable, checked and converted."""
    name, where = value.name, value.where
    info = component.info
    variable = info.variables.get(name) if info is not None else None
    if info is not None and variable is None:
        hint = did_you_mean(name, list(info.variables))
        reader.problems.append(Problem(where, value.line, value.path, f"parameter '{name}': the FMU {info.path.name} "
                                                                      f"of component '{component.name}' has no "
                                                                      f"variable '{name}'{hint}"))
        return
    # The same variable twice in one set, by any spelling (c.k and sys.c.k in a system's set, two
    # names a mapping renames to one, two FMI aliases of one value reference): refused, not "last wins".
    key = (variable.type, info.value_references[name]) if variable is not None and name in info.value_references \
        else name
    earlier = component.bound_by.get(key)
    if earlier is not None and earlier[0] == value.set_id:
        first = f"as its alias '{earlier[2]}' " if earlier[2] != name else ""
        reader.problems.append(Problem(where, value.line, value.path, f"parameter '{name}' of component "
                                                                      f"'{component.name}' is set twice in one "
                                                                      f"parameter set (first {first}at line "
                                                                      f"{earlier[1]}): which value is meant?"))
        return
    component.bound_by[key] = (value.set_id, value.line, name)
    if variable is not None and value.type not in SSV_TYPES.get(variable.type, (variable.type,)):
        reader.problems.append(Problem(where, value.line, value.path, f"parameter '{name}' has the wrong type: "
                                                                      f"ssv:{value.type} value {value.raw!r} for "
                                                                      f"the FMU's {variable.type} variable '{name}'"))
        return
    result = value.value
    if value.type == "Enumeration" and info is not None:
        items = info.enumerations.get(variable.declared_type or "", {})
        if result not in items:
            reader.problems.append(Problem(where, value.line, value.path, f"parameter '{name}': '{result}' is not an "
                                                                          f"item of {variable.declared_type} "
                                                                          f"({', '.join(items)})"))
            return
        result = items[result]
    if value.type == "Real" and value.unit and variable is not None and variable.unit \
            and not same_unit(value.unit, variable.unit, units):
        source, target = units.get(value.unit), units.get(variable.unit)
        scale = conversion(source, target) if source and target else None
        if scale is None:
            reader.problems.append(Problem(where, value.line, value.path, f"parameter '{name}' is given in "
                                                                          f"[{value.unit}] but the FMU variable is "
                                                                          f"in [{variable.unit}], and cosim knows no "
                                                                          f"conversion"))
            return
        result = scale[0] * result + scale[1]
        if math.isinf(result) and not math.isinf(value.value):
            reader.problems.append(Problem(where, value.line, value.path, f"parameter '{name}': {value.value!r} "
                                                                          f"[{value.unit}] overflows a double in "
                                                                          f"[{variable.unit}]"))
            return
    component.parameters[name] = result


def apply_values(top, reader: ElementReader, units: dict[str, UnitDef], imported) -> None:
    """The systems' parameter values, innermost systems first, so that an outer level wins."""
    for node in _innermost_first(top):
        for value in node.values:
            _bind_in_system(value, node, node, reader, units, imported, top)


def _innermost_first(node) -> list:
    result = []
    for sub in node.systems.values():
        result.extend(_innermost_first(sub))
    result.append(node)
    return result


def _bind_in_system(value: Value, node, origin, reader: ElementReader, units, imported, top) -> None:
    head, dot, rest = value.name.partition(".")
    if dot and head in node.components:
        bound = replace(value, name=rest)
        bind_to_component(bound, node.components[head], reader, units, reader.enumerations)
        return
    if dot and head in node.systems:
        bound = replace(value, name=rest)
        _bind_in_system(bound, node.systems[head], origin, reader, units, imported, top)
        return
    if value.name in node.connectors:
        connector = node.connectors[value.name]
        if node is top and connector.kind in ("input", "parameter"):
            imported.inputs[value.name] = (connector, value.value)
            return
        reader.problems.append(Problem(value.where, value.line, value.path, f"parameter '{value.name}': a value for "
                                                                            f"connector '{value.name}' of nested system "
                                                                            f"'{node.name}' is not supported (bind the "
                                                                            f"component variables it drives)"))
        return
    if dot and head == node.name and node is origin:
        bound = replace(value, name=rest)
        _bind_in_system(bound, node, None, reader, units, imported, top)
        return
    names = [*node.components, *node.systems, *node.connectors]
    reader.problems.append(Problem(value.where, value.line, value.path, f"parameter '{value.name}' of system "
                                                                        f"'{origin.name if origin else node.name}' "
                                                                        f"names no element or connector"
                                                                        f"{did_you_mean(head, names)} (its elements "
                                                                        f"and connectors: {', '.join(names)})"))
