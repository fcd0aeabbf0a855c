"""modelDescription.xml (FMI 2.0 and FMI 3.0) and buildDescription.xml from a ModelDefinition.

Both versions are written from the same definition by the same helpers, so they cannot disagree
on names, value references, units, start values or dependencies. The output is deterministic (no
generation date) so that an unchanged definition gives a byte-identical file.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

from cosim.documents.xsd import xs_double
from cosim.fmubuild.definition import ModelDefinition, Variable
from cosim.fmubuild.units import UNITS

GENERATION_TOOL = "cosim.fmubuild"
# The vendor annotation of a sampled controller (model.yaml ``sampled_outputs: true``): its outputs
# after doStep(t_k, h) are the command computed from the inputs at t_k. cosim's recorder then
# shows them in the row of t_k (docs/orchestrator.md); cosim.participants.fmu_archive reads it.
ANNOTATION_TOOL = "cosim"
SAMPLED_OUTPUTS = "SampledOutputs"
SAMPLED_OUTPUTS_TEXT = ("the outputs after doStep(t, h) are computed from the inputs at t and hold on [t, t + h) "
                        "(a sampled controller)")

LOG_CATEGORIES = (
    ("logEvents", "Life-cycle events: instantiation, mode changes, FMU state restore"),
    ("logStatusWarning", "Messages with status Warning"),
    ("logStatusDiscard", "Messages with status Discard"),
    ("logStatusError", "Messages with status Error: illegal calls, invalid arguments and parameters"),
    ("logStatusFatal", "Messages with status Fatal"),
    ("logAll", "All of the above"),
)


def number(value: float | int) -> str:
    """Shortest text that round-trips to the same double (C's strtod reads it back exactly);
    a non-finite value as its ``xs:double`` literal (``INF``, ``-INF``, ``NaN``)."""
    if isinstance(value, int):
        return str(value)
    if not math.isfinite(value):
        return xs_double(value)
    if value.is_integer() and abs(value) < 1e15:
        return str(int(value))
    return xs_double(value)


def _attrs(**kwargs) -> dict[str, str]:
    out = {}
    for key, value in kwargs.items():
        if value is None:
            continue
        if isinstance(value, bool):
            out[key] = "true" if value else "false"
        elif isinstance(value, (int, float)):
            out[key] = number(value)
        else:
            out[key] = str(value)
    return out


def _units(parent: ET.Element, d: ModelDefinition, fmi_version: int) -> None:
    used = sorted({v.unit for v in d.variables if v.unit})
    if not used:
        return
    defs = ET.SubElement(parent, "UnitDefinitions")
    for name in used:
        unit = UNITS[name]
        el = ET.SubElement(defs, "Unit", name=name)
        ET.SubElement(el, "BaseUnit", _attrs(**unit.base))
        for du in unit.display_units.values():
            ET.SubElement(el, "DisplayUnit", _attrs(name=du.name, factor=du.factor, offset=du.offset or None))


def _types(parent: ET.Element, d: ModelDefinition, fmi_version: int) -> None:
    types = {}
    for v in d.variables_for(fmi_version):
        if v.quantity:
            types.setdefault(v.quantity, v)
    if not types and not d.enumerations:
        return
    defs = ET.SubElement(parent, "TypeDefinitions")
    for quantity in sorted(types):
        v = types[quantity]
        attrs = _attrs(quantity=quantity, unit=v.unit, displayUnit=v.display_unit)
        if fmi_version == 2:
            ET.SubElement(ET.SubElement(defs, "SimpleType", name=quantity), "Real", attrs)
        else:
            ET.SubElement(defs, "Float64Type", {"name": quantity, **attrs})
    for enumeration in d.enumerations:
        if fmi_version == 2:
            element = ET.SubElement(ET.SubElement(defs, "SimpleType", name=enumeration.name), "Enumeration")
        else:
            element = ET.SubElement(defs, "EnumerationType", name=enumeration.name)
        for item in enumeration.items:
            ET.SubElement(element, "Item", _attrs(name=item.name, value=item.value, description=item.description or None))


def _header(root: ET.Element, d: ModelDefinition, fmi_version: int) -> None:
    _units(root, d, fmi_version)
    _types(root, d, fmi_version)
    cats = ET.SubElement(root, "LogCategories")
    for name, description in LOG_CATEGORIES:
        ET.SubElement(cats, "Category", name=name, description=description)
    e = d.default_experiment
    ET.SubElement(root, "DefaultExperiment", _attrs(startTime=e.start_time, stopTime=e.stop_time,
                                                    tolerance=e.tolerance, stepSize=e.step_size))


def _start_text(v: Variable) -> str | None:
    """The ``start`` attribute: numbers as they round-trip, booleans as true/false, arrays
    space-separated (FMI 3.0)."""
    def one(x):
        if isinstance(x, bool):
            return "true" if x else "false"
        return number(x)
    if v.start is None or v.info.kind in ("string", "binary"):
        return None
    if isinstance(v.start, tuple):
        return " ".join(one(x) for x in v.start)
    return one(v.start)


def _value_attrs(v: Variable, derivative: str | None) -> dict[str, str]:
    if v.info.kind == "float":
        # a strict bound (greater_than) is written as the inclusive min it implies, so importers
        # refuse what is certainly out of range before they start the FMU
        low = v.min if v.min is not None else v.greater_than
        return {**_attrs(declaredType=v.quantity), **({"start": _start_text(v)} if v.start is not None else {}),
                **_attrs(unit=v.unit, displayUnit=v.display_unit, min=low, max=v.max, derivative=derivative)}
    attrs = _attrs(declaredType=v.declared_type)
    if v.start is not None and v.info.kind not in ("string", "binary"):
        attrs["start"] = _start_text(v)
    if v.info.kind in ("integer", "enumeration"):
        attrs.update(_attrs(min=int(v.min) if v.min is not None else None,
                            max=int(v.max) if v.max is not None else None))
    return attrs


def _initial_attr(v: Variable) -> str | None:
    return None if v.causality in ("input", "independent") else v.initial


def _tostring(root: ET.Element) -> str:
    ET.indent(root, space="  ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def fmi2_model_description(d: ModelDefinition, sources: list[str]) -> str:
    """The FMI 2.0 modelDescription.xml; ``sources`` are the C files listed in <SourceFiles>."""
    variables = sorted(d.variables_for(2), key=lambda v: v.vr)
    index = {v.name: i + 1 for i, v in enumerate(variables)}  # FMI 2.0 refers to variables by index
    root = ET.Element("fmiModelDescription", _attrs(
        fmiVersion="2.0", modelName=d.name, guid=d.instantiation_token, description=d.description,
        generationTool=GENERATION_TOOL, variableNamingConvention="structured",
        numberOfEventIndicators=len(d.event_indicators)))
    common = dict(modelIdentifier=d.name, canNotUseMemoryManagementFunctions=True,
                  canGetAndSetFMUstate=d.fmu_state, canSerializeFMUstate=d.fmu_state,
                  canBeInstantiatedOnlyOncePerProcess=d.once_per_process or None)
    interfaces = []
    if d.model_exchange:
        interfaces.append(ET.SubElement(root, "ModelExchange", _attrs(**common, completedIntegratorStepNotNeeded=True)))
    if d.co_simulation:
        interfaces.append(ET.SubElement(root, "CoSimulation", _attrs(
            **common, canHandleVariableCommunicationStepSize=True)))
    for interface in interfaces:
        files = ET.SubElement(interface, "SourceFiles")
        for name in sources:
            ET.SubElement(files, "File", name=name)
    _header(root, d, 2)
    if d.sampled_outputs:
        tool = ET.SubElement(ET.SubElement(root, "VendorAnnotations"), "Tool", name=ANNOTATION_TOOL)
        ET.SubElement(tool, SAMPLED_OUTPUTS, description=SAMPLED_OUTPUTS_TEXT)
    mv = ET.SubElement(root, "ModelVariables")
    for v in variables:
        sv = ET.SubElement(mv, "ScalarVariable", _attrs(
            name=v.name, valueReference=v.vr, description=v.description or None, causality=v.causality,
            variability=v.variability, initial=_initial_attr(v)))
        derivative = str(index[v.derivative_of]) if v.derivative_of else None
        attrs = _value_attrs(v, derivative)
        if v.info.kind == "string" and v.start is not None:
            attrs["start"] = v.start
        ET.SubElement(sv, v.info.fmi2, attrs)

    def unknowns(parent: ET.Element, items: list[Variable], deps) -> None:
        for v in sorted(items, key=lambda x: index[x.name]):
            listed = " ".join(str(i) for i in sorted(index[n] for n in deps(v)))
            ET.SubElement(parent, "Unknown", index=str(index[v.name]), dependencies=listed)

    listed = set(index)
    ms = ET.SubElement(root, "ModelStructure")
    outputs = [v for v in d.outputs if v.name in listed]
    if outputs:
        unknowns(ET.SubElement(ms, "Outputs"), outputs, lambda v: v.depends or ())
    if d.derivatives:
        unknowns(ET.SubElement(ms, "Derivatives"), list(d.derivatives), lambda v: v.depends or ())
    initial = [v for v in d.initial_unknowns if v.name in listed]
    if initial:
        unknowns(ET.SubElement(ms, "InitialUnknowns"), initial,
                 lambda v: [n for n in d.initial_dependencies(v) if n in listed])
    return _tostring(root)


def fmi3_model_description(d: ModelDefinition) -> str:
    """The FMI 3.0 modelDescription.xml (sources are listed in sources/buildDescription.xml)."""
    vr = {v.name: v.vr for v in d.variables}
    root = ET.Element("fmiModelDescription", _attrs(
        fmiVersion="3.0", modelName=d.name, instantiationToken=d.instantiation_token,
        description=d.description, generationTool=GENERATION_TOOL, variableNamingConvention="structured"))
    common = dict(modelIdentifier=d.name, canGetAndSetFMUState=d.fmu_state, canSerializeFMUState=d.fmu_state,
                  canBeInstantiatedOnlyOncePerProcess=d.once_per_process or None)
    if d.model_exchange:
        ET.SubElement(root, "ModelExchange", _attrs(**common))
    if d.co_simulation:
        ET.SubElement(root, "CoSimulation", _attrs(**common, canHandleVariableCommunicationStepSize=True,
                                                   hasEventMode=False))
    _header(root, d, 3)
    mv = ET.SubElement(root, "ModelVariables")
    for v in sorted(d.variables_for(3), key=lambda v: v.vr):
        attrs = _attrs(name=v.name, valueReference=v.vr, description=v.description or None,
                       causality=v.causality, variability=v.variability, initial=_initial_attr(v))
        derivative = str(vr[v.derivative_of]) if v.derivative_of else None
        attrs.update(_value_attrs(v, derivative))
        if v.info.kind in ("string", "binary"):
            attrs["maxSize"] = str(v.capacity) if v.info.kind == "binary" else None
            attrs = {k: a for k, a in attrs.items() if a is not None}
        element = ET.SubElement(mv, v.type, attrs)
        if v.info.kind == "string" and v.start is not None:
            ET.SubElement(element, "Start", value=v.start)
        if v.info.kind == "binary" and v.start is not None:
            ET.SubElement(element, "Start", value=bytes(v.start).hex())
        for extent in v.dimensions:
            ET.SubElement(element, "Dimension", {"start": str(extent)} if isinstance(extent, int) else
                          {"valueReference": str(vr[extent])})

    def unknowns(tag: str, items, deps) -> None:
        for v in sorted(items, key=lambda x: x.vr):
            listed = " ".join(str(i) for i in sorted(vr[n] for n in deps(v)))
            ET.SubElement(ms, tag, valueReference=str(v.vr), dependencies=listed)

    ms = ET.SubElement(root, "ModelStructure")
    unknowns("Output", d.outputs, lambda v: v.depends or ())
    unknowns("ContinuousStateDerivative", d.derivatives, lambda v: v.depends or ())
    unknowns("InitialUnknown", d.initial_unknowns, d.initial_dependencies)
    for name in d.event_indicators:
        ET.SubElement(ms, "EventIndicator", valueReference=str(vr[name]))
    if d.sampled_outputs:
        annotation = ET.SubElement(ET.SubElement(root, "Annotations"), "Annotation", type=ANNOTATION_TOOL)
        ET.SubElement(annotation, SAMPLED_OUTPUTS, description=SAMPLED_OUTPUTS_TEXT)
    return _tostring(root)


def fmi3_build_description(d: ModelDefinition, sources: list[str]) -> str:
    """sources/buildDescription.xml of the FMI 3.0 FMU (read by e.g. ``fmpy compile``)."""
    root = ET.Element("fmiBuildDescription", fmiVersion="3.0")
    config = ET.SubElement(root, "BuildConfiguration", modelIdentifier=d.name)
    files = ET.SubElement(config, "SourceFileSet", language="C99")
    for name in sources:
        ET.SubElement(files, "SourceFile", name=name)
    return _tostring(root)


_FMI1_CAUSALITY = {"input": "input", "output": "output", "local": "internal", "parameter": "internal",
                   "calculatedParameter": "internal"}


def fmi1_model_description(d: ModelDefinition, interface: str) -> str:
    """The FMI 1.0 modelDescription.xml of the ``interface`` (co_simulation | model_exchange) FMU.

    FMI 1.0 declares parameters as variability "parameter" with causality "internal", locals as
    "internal", has no independent variable and no dependencies; ``fixed`` says whether a start
    value is the initial value (initial exact) or a guess (approx).
    """
    variables = sorted(d.variables_for(1), key=lambda v: v.vr)
    root = ET.Element("fmiModelDescription", _attrs(
        fmiVersion="1.0", modelName=d.name, modelIdentifier=d.name, guid=d.instantiation_token,
        description=d.description, generationTool=GENERATION_TOOL, variableNamingConvention="structured",
        numberOfContinuousStates=len(d.states), numberOfEventIndicators=len(d.event_indicators)))
    used = sorted({v.unit for v in variables if v.unit})
    if used:
        defs = ET.SubElement(root, "UnitDefinitions")
        for name in used:
            base = ET.SubElement(defs, "BaseUnit", unit=name)
            for du in UNITS[name].display_units.values():
                ET.SubElement(base, "DisplayUnitDefinition", _attrs(displayUnit=du.name, gain=du.factor,
                                                                    offset=du.offset or 0))
    quantities = {v.quantity: v for v in variables if v.quantity}
    if quantities or d.enumerations:
        types = ET.SubElement(root, "TypeDefinitions")
        for quantity in sorted(quantities):
            v = quantities[quantity]
            ET.SubElement(ET.SubElement(types, "Type", name=quantity), "RealType",
                          _attrs(quantity=quantity, unit=v.unit, displayUnit=v.display_unit))
        for enumeration in d.enumerations:
            element = ET.SubElement(ET.SubElement(types, "Type", name=enumeration.name), "EnumerationType")
            for item in enumeration.items:
                ET.SubElement(element, "Item", _attrs(name=item.name, description=item.description or None))
    e = d.default_experiment
    ET.SubElement(root, "DefaultExperiment", _attrs(startTime=e.start_time, stopTime=e.stop_time,
                                                    tolerance=e.tolerance))
    mv = ET.SubElement(root, "ModelVariables")
    for v in variables:
        parameter = v.causality in ("parameter", "calculatedParameter")
        sv = ET.SubElement(mv, "ScalarVariable", _attrs(
            name=v.name, valueReference=v.vr, description=v.description or None,
            variability="parameter" if parameter else v.variability, causality=_FMI1_CAUSALITY[v.causality]))
        attrs = _value_attrs(v, None)
        attrs.pop("derivative", None)
        if v.info.kind == "string" and v.start is not None:
            attrs["start"] = v.start
        if v.start is not None:
            attrs["fixed"] = "false" if v.initial == "approx" else "true"
        ET.SubElement(sv, v.info.fmi2, attrs)
    if interface == "co_simulation":
        implementation = ET.SubElement(ET.SubElement(root, "Implementation"), "CoSimulation_StandAlone")
        ET.SubElement(implementation, "Capabilities", _attrs(
            canHandleVariableCommunicationStepSize=True, canHandleEvents=True, canRejectSteps=False,
            canInterpolateInputs=False, maxOutputDerivativeOrder=0, canRunAsynchronuously=False,
            canSignalEvents=False, canBeInstantiatedOnlyOncePerProcess=False,
            canNotUseMemoryManagementFunctions=True))
    return _tostring(root)
