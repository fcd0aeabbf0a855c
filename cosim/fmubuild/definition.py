"""The single definition of a plant: what ``fmus/<Name>/model.yaml`` says, as frozen dataclasses.

Everything the build generates (both modelDescription.xml files, variables.h / variables.c) is
derived from a :class:`ModelDefinition`, and the tests compare the built FMUs against it. It is
read by :mod:`cosim.fmubuild.reader` and checked by :mod:`cosim.fmubuild.checks`.
"""

from __future__ import annotations

import hashlib
import json
import uuid
from dataclasses import asdict, dataclass
from typing import Any, Literal

from cosim.fmubuild.types import DEFAULT_MAX_SIZE, TYPE_INFO, TypeInfo

Causality = Literal["parameter", "calculatedParameter", "input", "output", "local", "independent",
                    "structuralParameter"]
Variability = Literal["constant", "fixed", "tunable", "discrete", "continuous"]
Initial = Literal["exact", "approx", "calculated"]
Kind = Literal["continuous", "discrete"]
Interface = Literal["co_simulation", "model_exchange"]

CAUSALITIES = ("parameter", "calculatedParameter", "input", "output", "local", "structuralParameter")
VARIABILITIES = ("constant", "fixed", "tunable", "discrete", "continuous")
INITIALS = ("exact", "approx", "calculated")
INTEGRATORS = ("rk4", "rk45")
INTERFACES = ("co_simulation", "model_exchange")
MAX_DIMS = 2  # FMU_MAX_DIMS of fmu_types.h

TIME_VR = 0
INTEGRATOR_STEP = "integrator_step"
MAX_VR = 2**32 - 1  # value references are unsigned 32-bit integers (fmi2ValueReference)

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
    type: str = "Float64"  # a key of TYPE_INFO
    start: Any = None  # number, bool, str, bytes, or a tuple of numbers for an array (row-major)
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
    dimensions: tuple[int | str, ...] = ()  # extents, or names of structural parameters (FMI 3.0)
    fmi_versions: tuple[int, ...] = (2, 3)  # the FMUs whose modelDescription.xml lists it
    declared_type: str | None = None  # Enumeration: the name of its type in `enumerations`
    max_size: int | None = None  # String / Binary: capacity in bytes

    @property
    def c_name(self) -> str:
        """The C field name: ``der(v)`` becomes ``der_v``."""
        return self.name.replace("der(", "der_").replace(")", "")

    @property
    def info(self) -> TypeInfo:
        return TYPE_INFO[self.type]

    @property
    def capacity(self) -> int:
        """Bytes of a String / Binary field (without a String's terminator)."""
        return self.max_size if self.max_size is not None else DEFAULT_MAX_SIZE


@dataclass(frozen=True)
class EnumerationItem:
    name: str
    value: int
    description: str = ""


@dataclass(frozen=True)
class Enumeration:
    """An enumeration type (FMI 2.0 SimpleType, FMI 3.0 EnumerationType)."""

    name: str
    items: tuple[EnumerationItem, ...]


@dataclass(frozen=True)
class DefaultExperiment:
    start_time: float = 0.0
    stop_time: float = 10.0
    step_size: float = 0.01
    tolerance: float | None = None  # relative tolerance of an adaptive integrator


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
    interfaces: tuple[str, ...] = ("co_simulation", "model_exchange")
    enumerations: tuple[Enumeration, ...] = ()
    event_indicators: tuple[str, ...] = ()  # Float64 variables whose values are the event indicators
    event_update_hook: bool = False
    fmi_versions: tuple[int, ...] = (2, 3)
    fault_hook: bool = False  # test FMUs: model_fault_overrun (model.h)
    release_hook: bool = False  # model_release at fmiFreeInstance (model.h)
    fmu_state: bool = True  # canGetAndSetFMUstate / canSerializeFMUstate
    once_per_process: bool = False  # canBeInstantiatedOnlyOncePerProcess
    # A sampled controller: the outputs after doStep(t_k, h) are the command computed from the
    # inputs at t_k, held over [t_k, t_k + h); written as a cosim vendor annotation (SAMPLED_OUTPUTS).
    sampled_outputs: bool = False

    @property
    def model_exchange(self) -> bool:
        return "model_exchange" in self.interfaces

    @property
    def co_simulation(self) -> bool:
        return "co_simulation" in self.interfaces

    def variables_for(self, fmi_version: int) -> tuple[Variable, ...]:
        """The variables the FMI ``fmi_version`` FMU lists (and its C table holds); FMI 1.0 has
        the FMI 2.0 ones, except the independent variable, which FMI 1.0 does not declare."""
        if fmi_version == 1:
            return tuple(v for v in self.variables if 2 in v.fmi_versions and v.causality != "independent")
        return tuple(v for v in self.variables if fmi_version in v.fmi_versions)

    def enumeration(self, name: str) -> Enumeration:
        for e in self.enumerations:
            if e.name == name:
                return e
        raise KeyError(f"{self.name} has no enumeration {name!r}")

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
        fields = asdict(self) | {"source": ""}
        if not self.sampled_outputs:
            del fields["sampled_outputs"]  # (the tokens of the FMUs built before the key existed stay)
        canonical = json.dumps(fields, sort_keys=True, default=str)
        digest = hashlib.sha256(canonical.encode("utf-8")).digest()
        return "{" + str(uuid.UUID(bytes=digest[:16], version=4)) + "}"


