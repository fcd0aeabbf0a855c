"""The single definition of a plant: ``fmus/<Name>/model.yaml`` read into frozen dataclasses.

Everything the build generates (both modelDescription.xml files, variables.h / variables.c) is
derived from a :class:`ModelDefinition`, and the tests compare the built FMUs against it. The
YAML format is documented in docs/fmus.md ("The plant definition"). :func:`load_definition`
collects every problem of a file and raises one :class:`~cosim.errors.FMUBuildError` listing
them all.
"""

from __future__ import annotations

import hashlib
import json
import math
import re
import uuid
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Literal

from cosim.errors import FMUBuildError
from cosim.fmubuild.units import UNITS

Causality = Literal["parameter", "calculatedParameter", "input", "output", "local", "independent"]
Variability = Literal["constant", "fixed", "tunable", "discrete", "continuous"]
Initial = Literal["exact", "approx", "calculated"]
VarType = Literal["Real", "Integer"]
Kind = Literal["continuous", "discrete"]

CAUSALITIES = ("parameter", "calculatedParameter", "input", "output", "local")
VARIABILITIES = ("constant", "fixed", "tunable", "discrete", "continuous")
INITIALS = ("exact", "approx", "calculated")
TYPES = ("Real", "Integer")
INTEGRATORS = ("rk4",)

TIME_VR = 0
INTEGRATOR_STEP = "integrator_step"

_VARIABLE_KEYS = {
    "name", "vr", "causality", "variability", "initial", "type", "start", "unit", "display_unit",
    "quantity", "description", "min", "max", "greater_than", "depends", "uses", "derivative_of",
}
_TOP_KEYS = {"name", "description", "kind", "integrator", "default_experiment", "validate_hook", "check_hook",
             "variables"}
_NAME = re.compile(r"^(?:der\([A-Za-z_][A-Za-z0-9_]*\)|[A-Za-z_][A-Za-z0-9_]*)$")
MAX_VR = 2**32 - 1  # value references are unsigned 32-bit integers (fmi2ValueReference)
# Names that cannot be C struct fields (variables.h): C99 keywords and the framework's macros.
_C_RESERVED = frozenset("""
    auto break case char const continue default do double else enum extern float for goto if inline int
    long register restrict return short signed sizeof static struct switch typedef union unsigned void
    volatile while _Bool _Complex _Imaginary bool true false NULL
""".split())
_EXPERIMENT_KEYS = ("start_time", "stop_time", "step_size")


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


@dataclass(frozen=True)
class Variable:
    """One model variable. ``depends`` lists the knowns (inputs and states) that the variable
    depends on during simulation (ModelStructure Outputs / Derivatives); ``uses`` the parameters
    its equation reads, which with ``depends`` gives the InitialUnknowns dependencies."""

    name: str
    vr: int
    causality: Causality
    variability: Variability
    initial: Initial | None
    type: VarType = "Real"
    start: float | int | None = None
    unit: str | None = None
    display_unit: str | None = None
    quantity: str | None = None
    description: str = ""
    min: float | None = None
    max: float | None = None
    greater_than: float | None = None
    depends: tuple[str, ...] | None = None
    uses: tuple[str, ...] = ()
    derivative_of: str | None = None

    @property
    def c_name(self) -> str:
        """The C field name: ``der(v)`` becomes ``der_v``."""
        return self.name.replace("der(", "der_").replace(")", "")


@dataclass(frozen=True)
class DefaultExperiment:
    start_time: float = 0.0
    stop_time: float = 10.0
    step_size: float = 0.01


@dataclass(frozen=True)
class ModelDefinition:
    """A plant as defined by its model.yaml (plus the framework's ``time`` and ``integrator_step``)."""

    name: str
    description: str
    kind: Kind
    variables: tuple[Variable, ...]
    default_experiment: DefaultExperiment
    integrator: str | None = None
    validate_hook: bool = False
    check_hook: bool = False
    source: str = ""

    @property
    def model_exchange(self) -> bool:
        return self.kind == "continuous"

    @property
    def co_simulation(self) -> bool:
        return True

    @property
    def states(self) -> tuple[Variable, ...]:
        """Continuous states in the order of their derivatives (the ME state vector order)."""
        return tuple(self.variable(d.derivative_of) for d in self.derivatives)

    @property
    def derivatives(self) -> tuple[Variable, ...]:
        """State derivatives by value reference: the order of ModelStructure, and so of the
        continuous state vector in Model Exchange (FMI 2.0 and 3.0 alike)."""
        return tuple(sorted((v for v in self.variables if v.derivative_of), key=lambda v: v.vr))

    @property
    def outputs(self) -> tuple[Variable, ...]:
        return tuple(v for v in self.variables if v.causality == "output")

    def variable(self, name: str) -> Variable:
        for v in self.variables:
            if v.name == name:
                return v
        raise KeyError(f"{self.name} has no variable {name!r}")

    @property
    def initial_unknowns(self) -> tuple[Variable, ...]:
        """Outputs, calculated parameters, states and derivatives whose initial value is computed."""
        chosen = {v.name for v in self.variables
                  if (v.causality == "output" and v.initial in ("approx", "calculated"))
                  or v.causality == "calculatedParameter"}
        for d in self.derivatives:
            for v in (self.variable(d.derivative_of), d):
                if v.initial in ("approx", "calculated"):
                    chosen.add(v.name)
        return tuple(v for v in self.variables if v.name in chosen)

    def initial_dependencies(self, var: Variable) -> tuple[str, ...]:
        """Knowns in Initialization Mode (parameters and inputs) that ``var`` depends on."""
        state_names = {s.name for s in self.states}
        found: set[str] = set(var.uses)
        for name in var.depends or ():
            dep = self.variable(name)
            if dep.causality == "input":
                found.add(name)
            elif name in state_names and name != var.name:
                found.update(self.initial_dependencies(dep))
        return tuple(v.name for v in self.variables if v.name in found)

    @property
    def instantiation_token(self) -> str:
        """A GUID derived from a hash of the definition: it changes whenever the interface does."""
        canonical = json.dumps(asdict(self) | {"source": ""}, sort_keys=True, default=str)
        digest = hashlib.sha256(canonical.encode("utf-8")).digest()
        return "{" + str(uuid.UUID(bytes=digest[:16], version=4)) + "}"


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
        _check(definition, problems)
    if problems:
        raise FMUBuildError(f"{path}: {len(problems)} problem(s) in the plant definition:\n"
                            + "\n".join(f"  {p}" for p in problems))
    assert definition is not None
    return ModelDefinition(**{**definition.__dict__, "source": str(path)})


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
    variables = [_time_variable()]
    for i, raw in enumerate(data.get("variables") or []):
        var = _parse_variable(raw, kind, f"variables[{i}]", problems)
        if var is not None:
            variables.append(var)
    integrator = None
    if kind == "continuous":
        spec = data.get("integrator")
        if not isinstance(spec, dict) or set(spec) != {"method", "step", "vr"}:
            problems.append("integrator must be a mapping {method: rk4, step: <s>, vr: <value reference>}")
        else:
            integrator = spec["method"]
            if integrator not in INTEGRATORS:
                problems.append(f"integrator.method must be one of {INTEGRATORS}, not {integrator!r}")
            variables.append(_integrator_variable(spec, problems))
    default_experiment = _default_experiment(data.get("default_experiment"), problems)
    name = data.get("name")
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z][A-Za-z0-9_]*", name):
        problems.append(f"name must be a C identifier, not {name!r}")
        name = "Invalid"
    return ModelDefinition(
        name=name,
        description=" ".join(str(data.get("description", "")).split()),
        kind=kind,
        variables=tuple(variables),
        default_experiment=default_experiment,
        integrator=integrator,
        validate_hook=bool(data.get("validate_hook", False)),
        check_hook=bool(data.get("check_hook", False)),
    )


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
    return experiment


def _time_variable() -> Variable:
    return Variable(name="time", vr=TIME_VR, causality="independent", variability="continuous",
                    initial=None, unit="s", quantity="Time", description="Simulation time")


def _integrator_variable(spec: dict, problems: list[str]) -> Variable:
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
        initial="exact", start=float(step), unit="s", quantity="Time", greater_than=0.0,
        description="Internal step of the fixed-step RK4 integrator of doStep (the last substep of "
                    "a communication step is shortened to end exactly on the communication point)")


def _parse_variable(raw: Any, kind: str, where: str, problems: list[str]) -> Variable | None:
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
    vtype = raw.get("type", "Real")
    if vtype not in TYPES:
        problems.append(f"{where}: type must be one of {TYPES}, not {vtype!r}")
        return None
    variability = raw.get("variability", _default_variability(causality, vtype))
    if variability not in VARIABILITIES:
        problems.append(f"{where}: variability must be one of {VARIABILITIES}, not {variability!r}")
    start = raw.get("start")
    initial = raw.get("initial", _default_initial(causality, start))
    if initial is not None and initial not in INITIALS:
        problems.append(f"{where}: initial must be one of {INITIALS}, not {initial!r}")
    vr = raw.get("vr")
    if not _is_int(vr) or not TIME_VR < vr <= MAX_VR:
        problems.append(f"{where}: vr must be an integer in {TIME_VR + 1}..{MAX_VR} ({TIME_VR} is time), "
                        f"not {vr!r}")
        vr = -1
    numbers = {}
    for key in ("start", "min", "max", "greater_than"):
        value = raw.get(key)
        if value is not None and not _is_number(value):
            problems.append(f"{where}: {key} must be a number, not {value!r}")
            value = None
        elif value is not None and not math.isfinite(value):
            problems.append(f"{where}: {key} must be finite, not {value!r}")
            value = None
        elif value is not None and vtype == "Integer" and key == "start" and value != int(value):
            problems.append(f"{where}: start of an Integer variable must be an integer, not {value!r}")
            value = None
        if value is not None:
            value = int(value) if vtype == "Integer" and key == "start" else float(value)
        numbers[key] = value
    depends = raw.get("depends")
    if depends is not None:
        depends = _names(depends, "depends", where, problems)
    uses = _names(raw.get("uses") or [], "uses", where, problems) or ()
    derivative_of = raw.get("derivative_of")
    if derivative_of is not None and not isinstance(derivative_of, str):
        problems.append(f"{where}: derivative_of must be a variable name, not {derivative_of!r}")
        derivative_of = None
    texts = {}
    for key in ("unit", "display_unit", "quantity"):
        value = raw.get(key)
        if value is not None and not isinstance(value, str):
            problems.append(f"{where}: {key} must be a string, not {value!r}")
            value = None
        texts[key] = value
    return Variable(
        name=name, vr=vr, causality=causality, variability=variability, initial=initial, type=vtype,
        description=" ".join(str(raw.get("description", "")).split()),
        depends=depends, uses=uses, derivative_of=derivative_of, **texts, **numbers,
    )


def _default_variability(causality: str, vtype: str) -> str:
    if causality in ("parameter", "calculatedParameter"):
        return "fixed"
    return "continuous" if vtype == "Real" else "discrete"


def _default_initial(causality: str, start: Any) -> str | None:
    if causality == "input":
        return None
    if causality == "parameter":
        return "exact"
    if causality == "calculatedParameter":
        return "calculated"
    return "exact" if start is not None else "calculated"


def _check(d: ModelDefinition, problems: list[str]) -> None:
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


def _check_variable(d: ModelDefinition, v: Variable, names: dict[str, Variable], problems: list[str]) -> None:
    if v.causality == "independent":
        return
    if v.unit is not None and v.unit not in UNITS:
        problems.append(f"{v.name}: unit {v.unit!r} is not in cosim/fmubuild/units.py")
    if v.display_unit is not None and (v.unit not in UNITS or v.display_unit not in UNITS[v.unit].display_units):
        problems.append(f"{v.name}: display unit {v.display_unit!r} is not defined for unit {v.unit!r}")
    if v.type == "Integer" and (v.unit is not None or v.variability == "continuous"):
        problems.append(f"{v.name}: an Integer variable has no unit and cannot be continuous")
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
        if state is None or state.type != "Real" or state.variability != "continuous":
            problems.append(f"{v.name}: derivative_of {v.derivative_of!r} is not a continuous Real variable")
        if v.depends is None:
            problems.append(f"{v.name}: a state derivative must list its dependencies (depends: [...])")
    state_names = {x.derivative_of for x in d.variables if x.derivative_of}
    for dep in v.depends or ():
        known = names.get(dep)
        if known is None or not (known.causality == "input" or dep in state_names):
            problems.append(f"{v.name}: depends on {dep!r}, which is neither an input nor a continuous state")
    for used in v.uses:
        p = names.get(used)
        if p is None or p.causality != "parameter":
            problems.append(f"{v.name}: uses {used!r}, which is not a parameter")
    for key in ("min", "max", "greater_than"):
        if getattr(v, key) is not None and v.causality != "parameter":
            problems.append(f"{v.name}: {key} is only supported on parameters")
