"""Cross-variable checks of a plant definition: uniqueness, references, units, dependencies, start
values, what exists only in FMI 3.0, arrays and structural parameters, enumerations, events."""

from __future__ import annotations

from cosim.errors import with_article
from cosim.fmubuild.definition import ModelDefinition, Variable
from cosim.fmubuild.units import UNITS


def check_definition(d: ModelDefinition, problems: list[str]) -> None:
    """Cross-variable checks: uniqueness, references, units, dependencies, start values."""
    names: dict[str, Variable] = {}
    vrs: dict[int, str] = {}
    c_names: set[str] = set()
    for v in d.variables:
        if v.name in names:
            problems.append(f"variable name {v.name!r} is defined twice")
        names[v.name] = v
        if v.vr in vrs:
            problems.append(f"value reference {v.vr} of {v.name!r} is already used by {vrs[v.vr]!r}")
        vrs[v.vr] = v.name
        if v.c_name in c_names:
            problems.append(f"C name {v.c_name!r} of {v.name!r} is not unique")
        c_names.add(v.c_name)
    states = set()
    for v in d.variables:
        _check_variable(d, v, names, problems)
        if v.derivative_of:
            states.add(v.derivative_of)
    quantities: dict[str, tuple] = {}
    for v in d.variables:
        if v.quantity:
            key = (v.unit, v.display_unit)
            if quantities.setdefault(v.quantity, key) != key:
                problems.append(f"quantity {v.quantity!r} is used with different units / display units")
    if d.kind == "discrete" and states:
        problems.append("a discrete plant cannot have continuous states (derivative_of)")
    if d.kind == "continuous" and not states:
        problems.append("a continuous plant needs at least one state (a variable with derivative_of)")
    _check_versions(d, names, problems)
    _check_events(d, names, problems)


def _check_versions(d: ModelDefinition, names: dict[str, Variable], problems: list[str]) -> None:
    """What exists only in FMI 3.0 is marked so, and nothing of FMI 2.0 refers to it."""
    for v in d.variables:
        if v.causality == "independent" or not {1, 2} & set(v.fmi_versions):
            continue
        only3 = ("its type " + v.type) if v.info.fmi2 is None else "its dimensions" if v.dimensions else \
            "causality structuralParameter" if v.causality == "structuralParameter" else None
        if only3:
            problems.append(f"{v.name}: {only3} exists only in FMI 3.0: add fmi_versions: [3] to the variable "
                            f"(the FMI 2.0 FMU then leaves it out) or to the plant")
        for other in (*(v.depends or ()), *v.uses, *((v.derivative_of,) if v.derivative_of else ())):
            if other in names and 2 not in names[other].fmi_versions:
                problems.append(f"{v.name}: refers to {other!r}, which the FMI 2.0 FMU leaves out "
                                f"(fmi_versions: [3]); mark {v.name!r} so too")
    if not d.variables_for(2)[1:] and 2 in d.fmi_versions:
        problems.append("the FMI 2.0 FMU would have no variables: set fmi_versions: [3] on the plant")
    if 1 in d.fmi_versions:
        for e in d.enumerations:
            if [i.value for i in e.items] != list(range(1, len(e.items) + 1)):
                problems.append(f"enumerations.{e.name}: FMI 1.0 numbers the items 1, 2, ...; give them those values")
        if d.fault_hook or any(v.causality == "calculatedParameter" for v in d.variables):
            problems.append("FMI 1.0 has no calculated parameters and no fault hook: remove 1 from fmi_versions")


def _check_events(d: ModelDefinition, names: dict[str, Variable], problems: list[str]) -> None:
    if (d.event_indicators or d.event_update_hook) and d.kind != "continuous":
        problems.append("events (event_indicators, event_update_hook) need kind: continuous")
    if d.event_indicators and d.integrator == "rk45":
        problems.append("event_indicators are located by the rk4 integrator only: use integrator.method rk4")
    for name in d.event_indicators:
        v = names.get(name)
        if v is None or v.type != "Float64" or v.dimensions or v.causality == "independent" \
                or set(v.fmi_versions) != set(d.fmi_versions):
            problems.append(f"event_indicators: {name!r} is not a scalar Float64 variable of every FMU")
    if len(set(d.event_indicators)) != len(d.event_indicators):
        problems.append("event_indicators: a variable is listed twice")


def _check_variable(d: ModelDefinition, v: Variable, names: dict[str, Variable], problems: list[str]) -> None:
    if v.causality == "independent":
        return
    if v.unit is not None and v.unit not in UNITS:
        problems.append(f"{v.name}: unit {v.unit!r} is not in cosim/fmubuild/units.py")
    if v.display_unit is not None and (v.unit not in UNITS or v.display_unit not in UNITS[v.unit].display_units):
        problems.append(f"{v.name}: display unit {v.display_unit!r} is not defined for unit {v.unit!r}")
    if v.info.kind != "float" and (v.unit is not None or v.variability == "continuous"):
        problems.append(f"{v.name}: {with_article(v.type)} variable has no unit and cannot be continuous")
    needs_start = v.causality == "input" or v.initial in ("exact", "approx")
    if needs_start and v.start is None:
        problems.append(f"{v.name}: needs a start value (causality {v.causality}, initial {v.initial})")
    if not needs_start and v.start is not None:
        problems.append(f"{v.name}: must not have a start value (initial {v.initial})")
    if v.causality == "parameter" and v.variability not in ("fixed", "tunable"):
        problems.append(f"{v.name}: a parameter must be fixed or tunable")
    if v.causality == "output" and v.depends is None:
        problems.append(f"{v.name}: an output must list its dependencies (depends: [...], may be empty)")
    if v.derivative_of is not None:
        state = names.get(v.derivative_of)
        if state is None or state.type != "Float64" or state.variability != "continuous" or state.dimensions:
            problems.append(f"{v.name}: derivative_of {v.derivative_of!r} is not a continuous scalar Float64 variable")
        if v.depends is None:
            problems.append(f"{v.name}: a state derivative must list its dependencies (depends: [...])")
        if v.dimensions:
            problems.append(f"{v.name}: a state derivative cannot be an array")
    state_names = {x.derivative_of for x in d.variables if x.derivative_of}
    for dep in v.depends or ():
        known = names.get(dep)
        if known is None or not (known.causality == "input" or dep in state_names):
            problems.append(f"{v.name}: depends on {dep!r}, which is neither an input nor a continuous state")
    for used in v.uses:
        p = names.get(used)
        if p is None or p.causality not in ("parameter", "structuralParameter"):
            problems.append(f"{v.name}: uses {used!r}, which is not a parameter")
    for key in ("min", "max", "greater_than"):
        if getattr(v, key) is not None and v.causality not in ("parameter", "structuralParameter"):
            problems.append(f"{v.name}: {key} is only supported on parameters")
    _check_typed(d, v, names, problems)


def _check_typed(d: ModelDefinition, v: Variable, names: dict[str, Variable], problems: list[str]) -> None:
    """Structural parameters, arrays, enumerations, strings."""
    if v.causality == "structuralParameter":
        if v.type != "UInt64" or v.variability != "fixed" or v.dimensions:
            problems.append(f"{v.name}: a structural parameter must be a scalar UInt64 with variability fixed")
    for extent in v.dimensions:
        if isinstance(extent, str):
            p = names.get(extent)
            if p is None or p.causality != "structuralParameter" or p.max is None:
                problems.append(f"{v.name}: dimension {extent!r} is not a structural parameter with a max")
    if v.dimensions and v.info.kind in ("string", "binary"):
        problems.append(f"{v.name}: arrays of {v.type} are not supported")
    if v.dimensions and isinstance(v.start, tuple):
        size = default_size(v, names)
        if size is not None and len(v.start) != size:
            problems.append(f"{v.name}: start has {len(v.start)} values, the array has {size} elements")
    if v.info.kind == "enumeration":
        try:
            items = {i.name: i.value for i in d.enumeration(v.declared_type or "").items}
        except KeyError:
            problems.append(f"{v.name}: declared_type must name one of enumerations "
                            f"({', '.join(e.name for e in d.enumerations) or 'none defined'})")
            return
        for value in v.start if isinstance(v.start, tuple) else (v.start,):
            if value is not None and value not in items and value not in items.values():
                problems.append(f"{v.name}: start {value!r} is not an item of {v.declared_type}")
    elif v.declared_type is not None:
        problems.append(f"{v.name}: declared_type is for Enumeration variables")
    if v.info.kind == "string" and isinstance(v.start, str) and len(v.start.encode()) > v.capacity:
        problems.append(f"{v.name}: start has more bytes than max_size = {v.capacity}")
    if v.info.kind == "binary" and isinstance(v.start, bytes) and len(v.start) > v.capacity:
        problems.append(f"{v.name}: start has more bytes than max_size = {v.capacity}")


def default_size(v: Variable, names: dict[str, Variable]) -> int | None:
    """Element count of ``v`` with its structural parameters at their start values (None: unknown)."""
    size = 1
    for extent in v.dimensions:
        if isinstance(extent, str):
            p = names.get(extent)
            if p is None or not isinstance(p.start, int):
                return None
            extent = p.start
        size *= extent
    return size


def capacity(v: Variable, names: dict[str, Variable]) -> int:
    """Elements the C field of ``v`` holds: structural dimensions at their max."""
    size = 1
    for extent in v.dimensions:
        size *= int(names[extent].max) if isinstance(extent, str) else extent
    return size


def resolved(d: ModelDefinition) -> ModelDefinition:
    """``d`` with enumeration start values given by item name replaced by the item's value."""
    from dataclasses import replace

    variables = []
    for v in d.variables:
        if v.info.kind == "enumeration" and v.declared_type:
            items = {i.name: i.value for i in d.enumeration(v.declared_type).items}
            start = tuple(items.get(x, x) for x in v.start) if isinstance(v.start, tuple) else items.get(v.start, v.start)
            v = replace(v, start=start)
        variables.append(v)
    return replace(d, variables=tuple(variables))
