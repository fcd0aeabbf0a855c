"""The start values a run gives an FMU (parameters, initial inputs), checked against its model
description before anything is loaded: causality and variability rules, the value's type and
range, ``min`` / ``max``, Enumeration items, array shapes, structural parameters."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from cosim.master.participant import Variable
from cosim.master.values import value_problem
from cosim.participants.fmi_rules import start_value_problem
from cosim.participants.fmu_archive import FMUInfo
from cosim.participants.fmu_variables import (
    Layout,
    array_value_problem,
    enumeration_problem,
    flat_values,
)


def check_start_value(variable: Variable, value: Any, fmi_version: int = 2) -> str | None:
    """Why ``value`` cannot be given to ``variable`` before the run (None when it can)."""
    rule = start_value_problem(variable.causality, variable.variability, variable.initial, fmi_version)
    if rule:
        return f"'{variable.name}' cannot be set: {rule}"
    problem = value_problem(variable.fmi_type, value, fmi_version)
    if problem:
        return f"'{variable.name}' is {variable.fmi_type}; {problem}"
    return None


def enumeration_items(info: FMUInfo, values: Mapping[str, Any]) -> dict[str, Any]:
    """``values`` with an Enumeration's item names (``mode0: Fast``) replaced by their values."""
    result = dict(values)
    for name, value in values.items():
        base = name.split("[")[0]
        mv = info.model_variables.get(base)
        if mv is None or mv.fmi_type != "Enumeration":
            continue
        items = info.enumerations.get(mv.declared_type or "", {})
        result[name] = [items.get(v, v) for v in value] if isinstance(value, list) else items.get(value, value)
    return result


def start_value_problems(info: FMUInfo, values: Mapping[str, Any]) -> dict[str, str]:
    """Problems of the start values ``values`` (model variable or element name -> value), by name.

    A whole array takes a list (flat or nested, row-major) or one value for every element; an
    element (``A[1,2]``) takes one value; an Enumeration its value or an item name. Structural
    parameters must be set by their own name.
    """
    values = enumeration_items(info, values)
    structural = {k: v for k, v in values.items() if k in info.model_variables
                  and info.model_variables[k].causality == "structuralParameter"}
    problems: dict[str, str] = {}
    for name, value in structural.items():
        mv = info.model_variables[name]
        problem = value_problem(mv.fmi_type, value, info.fmi_version)
        if problem:
            problems[name] = f"'{name}' is {mv.fmi_type}; {problem}"
    try:
        layout = Layout(info.model_variables, {k: int(v) for k, v in structural.items() if k not in problems})
    except (TypeError, ValueError) as exc:
        return {**problems, "": str(exc)}
    for name, value in values.items():
        if name in structural:
            continue
        base = info.model_variables.get(name.split("[")[0])
        item_problem = enumeration_problem(base, info.enumerations, value) if base is not None else None
        if item_problem:
            problems[name] = item_problem
            continue
        mv = info.model_variables.get(name)
        if mv is not None and mv.is_array:
            rule = start_value_problem(mv.causality, mv.variability, mv.initial, info.fmi_version)
            problem = f"'{name}' cannot be set: {rule}" if rule else array_value_problem(
                mv, layout.shapes[name], value, info.fmi_version)
        elif name in layout.variables:
            problem = check_start_value(layout.variables[name], value, info.fmi_version)
        else:
            problem = f"no variable named '{name}'"
        if not problem and base is not None:
            problem = next(filter(None, map(base.bound_problem, flat_values(value))), None)
        if problem:
            problems[name] = problem
    return problems
