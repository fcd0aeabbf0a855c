"""Parameter bindings of an SSD component: ``ssd:ParameterBinding`` with an ``ssv:ParameterSet``
from a ``.ssv`` file (relative to the SSD) or inline in ``ssd:ParameterValues``.

``prefix`` is stripped from parameter names; each value must have the FMU variable's type
(ssv:Real for Real, ssv:Integer for Integer, ...); bindings apply in document order, later
values win; a value given in another unit than the variable's is converted.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from cosim.errors import did_you_mean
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
from cosim.ssp.units import UnitDef, conversion
from cosim.ssp.xml import parse, qname


def read_binding(element, reader: ElementReader, component: Component, root_dir: Path, ssd_dir: Path,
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


def _read_parameter_set(element, reader: ElementReader, component: Component, prefix: str,
                        units: dict[str, UnitDef], where: str) -> None:
    path = f"{component.path}/{label(element)}"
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
            local_units.update(read_units(child, reader, path, where))
        elif cname == "ssv:Annotations":
            reader.annotations(child, path)
        elif cname == "ssv:Enumerations" and len(child) == 0:
            continue
        else:
            reader.unsupported(child, path, "", where)
    for parameter in parameters if parameters is not None else []:
        _read_parameter(parameter, reader, component, prefix, local_units, where, path)


def _read_parameter(element, reader: ElementReader, component: Component, prefix: str,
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
            value: Any = xs_float(raw, infinite=True)
        elif vtype == "Integer":
            value = int(raw.strip())
        elif vtype == "Boolean":
            value = xs_bool(raw)
        else:
            value = raw
    except ValueError as exc:
        reader.problem(value_element, path, f"parameter '{name}': invalid ssv:{vtype} value {raw!r}: {exc}", where)
        return
    unit = value_element.get("unit")
    if vtype == "Real" and unit and variable is not None and variable.unit and not same_unit(unit, variable.unit, units):
        source, target = units.get(unit), units.get(variable.unit)
        scale = conversion(source, target) if source and target else None
        if scale is None:
            reader.problem(value_element, path, f"parameter '{name}' is given in [{unit}] but the FMU variable "
                                                f"is in [{variable.unit}], and cosim knows no conversion", where)
            return
        value = scale[0] * value + scale[1]
    component.parameters[name] = value
