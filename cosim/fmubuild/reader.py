"""Read ``fmus/<Name>/model.yaml`` into a :class:`~cosim.fmubuild.definition.ModelDefinition`.

:func:`load_definition` collects every problem of a file (here and in
:mod:`cosim.fmubuild.checks`) and raises one :class:`~cosim.errors.FMUBuildError` listing them
all. The YAML format is documented in docs/fmus.md ("The plant definition").
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

from cosim.errors import FMUBuildError, with_article
from cosim.fmubuild.checks import check_definition, resolved
from cosim.fmubuild.definition import (
    CAUSALITIES,
    INITIALS,
    INTEGRATOR_STEP,
    INTEGRATORS,
    INTERFACES,
    MAX_DIMS,
    MAX_VR,
    TIME_VR,
    VARIABILITIES,
    DefaultExperiment,
    Enumeration,
    EnumerationItem,
    ModelDefinition,
    Variable,
)
from cosim.fmubuild.types import TYPE_ALIASES, TYPE_INFO, TYPES, TypeInfo

_VARIABLE_KEYS = {
    "name", "vr", "causality", "variability", "initial", "type", "start", "unit", "display_unit",
    "quantity", "description", "min", "max", "greater_than", "depends", "uses", "derivative_of",
    "dimensions", "fmi_versions", "declared_type", "max_size",
}
_TOP_KEYS = {"name", "description", "kind", "integrator", "default_experiment", "validate_hook", "check_hook",
             "variables", "interfaces", "enumerations", "event_indicators", "event_update_hook", "fmi_versions",
             "fault_hook", "release_hook", "fmu_state", "once_per_process", "sampled_outputs"}
_NAME = re.compile(r"^(?:der\([A-Za-z_][A-Za-z0-9_]*\)|[A-Za-z_][A-Za-z0-9_]*)$")
# Names that cannot be C struct fields (variables.h): C99 keywords and the framework's macros.
_C_RESERVED = frozenset("""
    auto break case char const continue default do double else enum extern float for goto if inline int
    long register restrict return short signed sizeof static struct switch typedef union unsigned void
    volatile while _Bool _Complex _Imaginary bool true false NULL
""".split())
_EXPERIMENT_KEYS = ("start_time", "stop_time", "step_size", "tolerance")


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _names(value: Any, key: str, where: str, problems: list[str]) -> tuple[str, ...] | None:
    """A list of variable names (``depends``, ``uses``); a problem and None for anything else."""
    if not isinstance(value, list) or not all(isinstance(item, str) for item in value):
        problems.append(f"{where}: {key} must be a list of variable names, not {value!r}")
        return None
    return tuple(value)


def load_definition(path: Path) -> ModelDefinition:
    """Read and check ``path`` (a model.yaml); raise FMUBuildError listing every problem."""
    from cosim.documents.loader import load_yaml
    from cosim.errors import ConfigError

    path = Path(path)
    try:  # the run files' reader: safe, YAML 1.2 floats (1e-3), duplicate keys are errors
        data = load_yaml(path)
    except ConfigError as exc:
        raise FMUBuildError(f"{path}: cannot read the plant definition: "
                            + "; ".join(str(p) for p in exc.problems)) from exc
    problems: list[str] = []
    definition = _parse(data, problems)
    if definition is not None:
        check_definition(definition, problems)
    if problems:
        raise FMUBuildError(f"{path}: {len(problems)} problem(s) in the plant definition:\n"
                            + "\n".join(f"  {p}" for p in problems))
    assert definition is not None
    return resolved(ModelDefinition(**{**definition.__dict__, "source": str(path)}))


def _parse(data: Any, problems: list[str]) -> ModelDefinition | None:
    if not isinstance(data, dict):
        problems.append("the file must be a mapping with keys name, kind, variables, ...")
        return None
    for key in sorted(set(data) - _TOP_KEYS):
        problems.append(f"unknown key {key!r} (known: {', '.join(sorted(_TOP_KEYS))})")
    kind = data.get("kind")
    if kind not in ("continuous", "discrete"):
        problems.append(f"kind must be 'continuous' or 'discrete', not {kind!r}")
        kind = "continuous"
    versions = _fmi_versions(data.get("fmi_versions", [2, 3]), "fmi_versions", problems)
    variables = [_time_variable()]
    for i, raw in enumerate(data.get("variables") or []):
        var = _parse_variable(raw, kind, f"variables[{i}]", versions, problems)
        if var is not None:
            variables.append(var)
    integrator = None
    if kind == "continuous":
        spec = data.get("integrator")
        if not isinstance(spec, dict) or set(spec) != {"method", "step", "vr"}:
            problems.append("integrator must be a mapping {method: rk4 | rk45, step: <s>, vr: <value reference>}")
        else:
            integrator = spec["method"]
            if integrator not in INTEGRATORS:
                problems.append(f"integrator.method must be one of {INTEGRATORS}, not {integrator!r}")
            variables.append(_integrator_variable(spec, versions, problems))
    default_experiment = _default_experiment(data.get("default_experiment"), problems)
    name = data.get("name")
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z][A-Za-z0-9_]*", name):
        problems.append(f"name must be a C identifier, not {name!r}")
        name = "Invalid"
    default_interfaces = ["co_simulation", "model_exchange"] if kind == "continuous" else ["co_simulation"]
    interfaces = data.get("interfaces", default_interfaces)
    if (not isinstance(interfaces, list) or not interfaces or any(i not in INTERFACES for i in interfaces)
            or len(set(interfaces)) != len(interfaces)):
        problems.append(f"interfaces must be a list of {', '.join(INTERFACES)}, not {interfaces!r}")
        interfaces = default_interfaces
    if kind == "discrete" and "model_exchange" in interfaces:
        problems.append("a discrete plant (kind: discrete) has no Model Exchange interface")
    indicators = data.get("event_indicators", [])
    indicators = _names(indicators, "event_indicators", "the plant", problems) or ()
    return ModelDefinition(
        name=name,
        description=" ".join(str(data.get("description", "")).split()),
        kind=kind,
        variables=tuple(variables),
        default_experiment=default_experiment,
        integrator=integrator,
        validate_hook=bool(data.get("validate_hook", False)),
        check_hook=bool(data.get("check_hook", False)),
        interfaces=tuple(i for i in INTERFACES if i in interfaces),
        enumerations=_enumerations(data.get("enumerations", {}), problems),
        event_indicators=indicators,
        event_update_hook=bool(data.get("event_update_hook", False)),
        fault_hook=bool(data.get("fault_hook", False)),
        release_hook=bool(data.get("release_hook", False)),
        fmu_state=bool(data.get("fmu_state", True)),
        once_per_process=bool(data.get("once_per_process", False)),
        sampled_outputs=bool(data.get("sampled_outputs", False)),
        fmi_versions=versions,
    )


def _fmi_versions(raw: Any, where: str, problems: list[str]) -> tuple[int, ...]:
    if not isinstance(raw, list) or not raw or any(v not in (1, 2, 3) for v in raw) or len(set(raw)) != len(raw):
        problems.append(f"{where} must be a list of FMI versions (1, 2, 3), not {raw!r}")
        return (2, 3)
    return tuple(sorted(raw))


def _enumerations(raw: Any, problems: list[str]) -> tuple[Enumeration, ...]:
    """``enumerations: {Mode: [Off, On]}`` (values 1, 2, ...) or ``{Mode: {Off: 0, On: 5}}``."""
    if not isinstance(raw, dict):
        problems.append(f"enumerations must be a mapping of type names to items, not {raw!r}")
        return ()
    result = []
    for name, items in raw.items():
        if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_.]*", name):
            problems.append(f"enumerations: {name!r} is not a type name")
            continue
        if isinstance(items, list):
            items = {item: i + 1 for i, item in enumerate(items)}
        if (not isinstance(items, dict) or not items
                or not all(isinstance(k, str) and k and _is_int(v) for k, v in items.items())):
            problems.append(f"enumerations.{name}: expected a list of item names or a mapping of names to "
                            f"integer values, not {items!r}")
            continue
        if len(set(items.values())) != len(items):
            problems.append(f"enumerations.{name}: two items have the same value")
        low, high = TYPE_INFO["Enumeration"].low, TYPE_INFO["Enumeration"].high
        if any(not low <= v <= high for v in items.values()):
            problems.append(f"enumerations.{name}: item values must fit a 32-bit integer (FMI 2.0)")
        result.append(Enumeration(name, tuple(EnumerationItem(k, v) for k, v in items.items())))
    return tuple(result)


def _default_experiment(raw: Any, problems: list[str]) -> DefaultExperiment:
    if raw is None:
        return DefaultExperiment()
    if not isinstance(raw, dict):
        problems.append(f"default_experiment must be a mapping with keys {', '.join(_EXPERIMENT_KEYS)}, "
                        f"not {raw!r}")
        return DefaultExperiment()
    bad = False
    for key in sorted(set(raw) - set(_EXPERIMENT_KEYS)):
        problems.append(f"default_experiment: unknown key {key!r} (known: {', '.join(_EXPERIMENT_KEYS)})")
        bad = True
    for key in _EXPERIMENT_KEYS:
        value = raw.get(key)
        if key in raw and (not _is_number(value) or not math.isfinite(value)):
            problems.append(f"default_experiment.{key} must be a finite number, not {value!r}")
            bad = True
    if bad:
        return DefaultExperiment()
    experiment = DefaultExperiment(**raw)  # as written: the instantiation token hashes these values
    if not experiment.step_size > 0:
        problems.append(f"default_experiment.step_size must be > 0, not {experiment.step_size!r}")
    if not experiment.stop_time > experiment.start_time:
        problems.append(f"default_experiment.stop_time ({experiment.stop_time!r}) must be after start_time "
                        f"({experiment.start_time!r})")
    if experiment.tolerance is not None and not experiment.tolerance > 0:
        problems.append(f"default_experiment.tolerance must be > 0, not {experiment.tolerance!r}")
    return experiment


def _time_variable() -> Variable:
    return Variable(name="time", vr=TIME_VR, causality="independent", variability="continuous",
                    initial=None, unit="s", quantity="Time", description="Simulation time")


def _integrator_variable(spec: dict, versions: tuple[int, ...], problems: list[str]) -> Variable:
    step = spec.get("step")
    if not _is_number(step) or not math.isfinite(step) or not step > 0:
        problems.append(f"integrator.step must be a finite number > 0, not {step!r}")
        step = 1e-3
    vr = spec.get("vr")
    if not _is_int(vr) or not TIME_VR < vr <= MAX_VR:
        problems.append(f"integrator.vr must be an integer in {TIME_VR + 1}..{MAX_VR} ({TIME_VR} is time), "
                        f"not {vr!r}")
        vr = -1
    return Variable(
        name=INTEGRATOR_STEP, vr=vr, causality="parameter", variability="fixed",
        initial="exact", start=float(step), unit="s", quantity="Time", greater_than=0.0, fmi_versions=versions,
        description="Internal step of the fixed-step RK4 integrator of doStep (the last substep of "
                    "a communication step is shortened to end exactly on the communication point)"
        if spec.get("method") != "rk45" else
        "Largest step of the adaptive Dormand-Prince 5(4) integrator of doStep (its relative tolerance "
        "is the experiment's)")


def _parse_variable(raw: Any, kind: str, where: str, versions: tuple[int, ...],
                    problems: list[str]) -> Variable | None:
    if not isinstance(raw, dict):
        problems.append(f"{where}: must be a mapping")
        return None
    for key in sorted(set(raw) - _VARIABLE_KEYS):
        problems.append(f"{where}: unknown key {key!r}")
    name = raw.get("name")
    if (not isinstance(name, str) or not _NAME.match(name) or name in ("time", INTEGRATOR_STEP)
            or name.replace("der(", "der_").replace(")", "") in _C_RESERVED):
        problems.append(f"{where}: invalid or reserved name {name!r} (a C identifier, or der(<identifier>), "
                        f"not a C keyword, 'time' or '{INTEGRATOR_STEP}')")
        return None
    where = f"{where} ({name})"
    causality = raw.get("causality")
    if causality not in CAUSALITIES:
        problems.append(f"{where}: causality must be one of {CAUSALITIES}, not {causality!r}")
        return None
    vtype = raw.get("type", "Float64")
    if vtype not in TYPES:
        problems.append(f"{where}: type must be one of {', '.join(TYPES)}, not {vtype!r}")
        return None
    vtype = TYPE_ALIASES.get(vtype, vtype)
    info = TYPE_INFO[vtype]
    variability = raw.get("variability", _default_variability(causality, vtype))
    if variability not in VARIABILITIES:
        problems.append(f"{where}: variability must be one of {VARIABILITIES}, not {variability!r}")
    initial = raw.get("initial", _default_initial(causality, raw.get("start")))
    if initial is not None and initial not in INITIALS:
        problems.append(f"{where}: initial must be one of {INITIALS}, not {initial!r}")
    vr = raw.get("vr")
    if not _is_int(vr) or not TIME_VR < vr <= MAX_VR:
        problems.append(f"{where}: vr must be an integer in {TIME_VR + 1}..{MAX_VR} ({TIME_VR} is time), "
                        f"not {vr!r}")
        vr = -1
    dimensions = _dimensions(raw.get("dimensions", []), where, problems)
    numbers = {key: _bound(raw.get(key), key, info, where, problems) for key in ("min", "max", "greater_than")}
    start = _start(raw.get("start"), info, dimensions, where, problems)
    depends = raw.get("depends")
    if depends is not None:
        depends = _names(depends, "depends", where, problems)
    uses = _names(raw.get("uses") or [], "uses", where, problems) or ()
    derivative_of = raw.get("derivative_of")
    if derivative_of is not None and not isinstance(derivative_of, str):
        problems.append(f"{where}: derivative_of must be a variable name, not {derivative_of!r}")
        derivative_of = None
    texts = {}
    for key in ("unit", "display_unit", "quantity", "declared_type"):
        value = raw.get(key)
        if value is not None and not isinstance(value, str):
            problems.append(f"{where}: {key} must be a string, not {value!r}")
            value = None
        texts[key] = value
    max_size = raw.get("max_size")
    if max_size is not None and (info.kind not in ("string", "binary") or not _is_int(max_size)
                                 or not 0 < max_size <= 2**20):
        problems.append(f"{where}: max_size is the capacity in bytes (1..2^20) of a String or Binary variable, "
                        f"not {max_size!r}")
        max_size = None
    fmi_versions = _fmi_versions(raw["fmi_versions"], f"{where}: fmi_versions", problems) \
        if "fmi_versions" in raw else versions
    return Variable(
        name=name, vr=vr, causality=causality, variability=variability, initial=initial, type=vtype,
        description=" ".join(str(raw.get("description", "")).split()), start=start,
        depends=depends, uses=uses, derivative_of=derivative_of, dimensions=dimensions,
        fmi_versions=tuple(v for v in fmi_versions if v in versions), max_size=max_size, **texts, **numbers,
    )


def _dimensions(raw: Any, where: str, problems: list[str]) -> tuple[int | str, ...]:
    if not isinstance(raw, list) or len(raw) > MAX_DIMS or not all(
            (_is_int(d) and d > 0) or (isinstance(d, str) and d) for d in raw):
        problems.append(f"{where}: dimensions must be a list of at most {MAX_DIMS} positive extents or names of "
                        f"structural parameters, not {raw!r}")
        return ()
    return tuple(raw)


def _bound(value: Any, key: str, info: TypeInfo, where: str, problems: list[str]) -> float | None:
    if value is None:
        return None
    if not _is_number(value):
        problems.append(f"{where}: {key} must be a number, not {value!r}")
        return None
    if not math.isfinite(value):
        problems.append(f"{where}: {key} must be finite, not {value!r}")
        return None
    if info.kind not in ("float", "integer", "enumeration"):
        problems.append(f"{where}: {key} is only for numeric variables, not {info.name}")
        return None
    return float(value)


def _scalar_start(value: Any, info: TypeInfo, where: str, problems: list[str]) -> Any:
    """A start value of the variable's type (an enumeration item is checked against its type later)."""
    bad = None
    if info.kind == "float":
        if _is_number(value) and not math.isfinite(value):
            problems.append(f"{where}: start must be finite, not {value!r}")
            return None
        if not _is_number(value):
            problems.append(f"{where}: start must be a number, not {value!r}")
            return None
        return float(value)
    elif info.kind in ("integer", "enumeration"):
        if info.kind == "enumeration" and isinstance(value, str):
            return value  # an item name
        if _is_number(value) and float(value).is_integer():
            value = int(value)
        if not _is_int(value) or (info.low is not None and not info.low <= value <= info.high):
            bad = f"an integer in {info.low}..{info.high}"
        else:
            return value
    elif info.kind == "boolean":
        if not isinstance(value, bool):
            bad = "true or false"
        else:
            return value
    elif info.kind == "string":
        if not isinstance(value, str):
            bad = "a string"
        else:
            return value
    elif info.kind == "binary":
        if isinstance(value, str) and re.fullmatch(r"(?:[0-9A-Fa-f]{2})*", value):
            return bytes.fromhex(value)
        bad = "a string of hexadecimal byte values (\"0a1b\")"
    problems.append(f"{where}: start of {with_article(info.name)} variable must be {bad}, not {value!r}")
    return None


def _start(value: Any, info: TypeInfo, dimensions: tuple, where: str, problems: list[str]) -> Any:
    if value is None:
        return None
    if dimensions and isinstance(value, list):
        values = [_scalar_start(v, info, where, problems) for v in value]
        return None if any(v is None for v in values) else tuple(values)
    if isinstance(value, list):
        problems.append(f"{where}: a list start value needs dimensions")
        return None
    return _scalar_start(value, info, where, problems)


def _default_variability(causality: str, vtype: str) -> str:
    if causality in ("parameter", "calculatedParameter", "structuralParameter"):
        return "fixed"
    return "continuous" if TYPE_INFO[vtype].kind == "float" else "discrete"


def _default_initial(causality: str, start: Any) -> str | None:
    if causality == "input":
        return None
    if causality in ("parameter", "structuralParameter"):
        return "exact"
    if causality == "calculatedParameter":
        return "calculated"
    return "exact" if start is not None else "calculated"
