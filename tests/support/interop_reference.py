"""Shared data and the reference loop for the importer interoperability tests.

The importer tests (``test_interop_libcosim.py``, ``test_interop_ecos.py``) run our FMUs in a
third-party master and compare every recorded output with :func:`run_fmpy`, a plain fmpy loop
over ``FMU2Slave`` / ``FMU3Slave`` that steps the same binaries with the same step size, start
values and connections.

Ordering semantics (both importers, read from their sources and checked with a two-integrator
chain): every instance does ``doStep(t_k, h)`` with the inputs it held at ``t_k``; only after
all instances have stepped are outputs copied to the connected inputs (Jacobi). Before the first
step, connections are transferred once more after initialization, so a sink starts with its
source's initial output. :func:`run_fmpy` does exactly that, and it passes the FMUs the same
communication points and step sizes (as doubles) as the importer under test: libcosim counts
time in integer nanoseconds and passes ``h_k = t_{k+1} - t_k`` of the converted time points,
Ecos accumulates ``t += h`` in double. Those differ from ``k*h`` in the last bits, and a model
can be sensitive to that (see ``test_stepper_is_insensitive_to_step_size_round_off``).
"""

from __future__ import annotations

import shutil
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType

import numpy as np

STEP = 0.01  # communication step [s]
N_STEPS = 1000  # 10 s

Value = float | int | bool


@dataclass(frozen=True)
class Instance:
    """One FMU instance: its name, the FMU file and the start values set in initialization mode.

    ``start`` holds parameters and (constant) inputs alike; ints are written to Integer/Int32
    variables, floats to Real/Float64 ones.
    """

    name: str
    fmu: Path
    start: Mapping[str, Value] = field(default_factory=dict)


@dataclass(frozen=True)
class Connection:
    """``source`` output -> ``sink`` input, each as ``(instance name, variable name)``."""

    source: tuple[str, str]
    sink: tuple[str, str]


# Non-default parameters and non-trivial constant inputs per plant. The keys must exist in the
# FMU's modelDescription.xml (test_cases_match_model_description checks that).
CASES: Mapping[str, Mapping[str, Value]] = MappingProxyType(
    {
        "VehicleLongitudinal": {
            "m": 1200.0,
            "Cd": 0.35,
            "k_beta": 1.5,
            "v0": 5.0,
            "x0": 2.0,
            "u": 1.5,
            "theta": 0.04,
            "s": 0.3,
        },
        "BicycleLateral": {
            "vx": 15.0,
            "m": 1400.0,
            "Cf": 21000.0,
            "psi0": 0.05,
            "Y0": 1.0,
            "delta": 0.03,
        },
        "StepperActuator": {
            "gear_ratio": 5.0,
            "microsteps": 4,
            "max_step_rate": 400.0,
            "delta0": 0.01,
            "delta_cmd": 0.25,
        },
    }
)
OUTPUTS: Mapping[str, tuple[str, ...]] = MappingProxyType(
    {
        "VehicleLongitudinal": ("v", "x", "a"),
        "BicycleLateral": ("y", "ydot", "psi", "psidot", "X", "Y"),
        "StepperActuator": ("delta",),
    }
)

# The chained case: the stepper drives the bicycle's steering angle.
CHAIN_STEPPER = {"gear_ratio": 5.0, "max_step_rate": 400.0, "delta_cmd": 0.05}
CHAIN_BICYCLE = {"vx": 12.0}
CHAIN_CONNECTION = Connection(("stepper", "delta"), ("bicycle", "delta"))
CHAIN_OUTPUTS = {"stepper": ("delta",), "bicycle": ("y", "psi", "psidot", "Y")}

Results = dict[tuple[str, str], np.ndarray]


class _Slave:
    """An fmpy FMU2Slave/FMU3Slave with typed get/set by variable name."""

    def __init__(self, instance: Instance, workdir: Path):
        import fmpy
        from fmpy.fmi2 import FMU2Slave
        from fmpy.fmi3 import FMU3Slave

        md = fmpy.read_model_description(str(instance.fmu))
        unzipdir = fmpy.extract(str(instance.fmu), unzipdir=str(workdir / instance.name))
        self.fmi3 = md.fmiVersion.startswith("3")
        self.vars = {v.name: v for v in md.modelVariables}
        cls = FMU3Slave if self.fmi3 else FMU2Slave
        self.fmu = cls(
            guid=md.guid,
            unzipDirectory=unzipdir,
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName=instance.name,
        )
        self.fmu.instantiate()

    # fmpy names its accessors after the FMI type: setReal/setInteger (FMI 2),
    # setFloat64/setInt32/... (FMI 3), setBoolean (both).
    def set(self, name: str, value: Value) -> None:
        var = self.vars[name]
        getattr(self.fmu, "set" + var.type)([var.valueReference], [value])

    def get(self, name: str) -> Value:
        var = self.vars[name]
        return getattr(self.fmu, "get" + var.type)([var.valueReference])[0]

    def enter_initialization(self) -> None:
        if self.fmi3:
            self.fmu.enterInitializationMode(startTime=0.0)
        else:
            self.fmu.setupExperiment(startTime=0.0)
            self.fmu.enterInitializationMode()

    def do_step(self, t: float, h: float) -> None:
        self.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)

    def close(self) -> None:
        self.fmu.terminate()
        self.fmu.freeInstance()


Grid = Sequence[tuple[float, float]]


def uniform_grid(step: float = STEP, n_steps: int = N_STEPS) -> Grid:
    """Communication points ``(t_k, h)`` with ``t_k = k * step``: what fmpy's own loop uses."""
    return [(k * step, step) for k in range(n_steps)]


def run_fmpy(
    instances: list[Instance],
    connections: list[Connection],
    record: Mapping[str, tuple[str, ...]],
    grid: Grid,
) -> Results:
    """Step ``instances`` with fmpy in Jacobi order; return each recorded signal after each step.

    ``grid`` lists the ``(currentCommunicationPoint, communicationStepSize)`` of each doStep, so
    the reference can pass exactly the doubles an importer passes (they differ in the last bits
    between importers). Returns ``{(instance, variable): array}``, the value after each step.
    """
    n_steps = len(grid)
    workdir = Path(tempfile.mkdtemp(prefix="cosim-fmpy-ref-"))
    try:
        slaves = {inst.name: _Slave(inst, workdir) for inst in instances}
        for inst in instances:
            slave = slaves[inst.name]
            slave.enter_initialization()
            for name, value in inst.start.items():
                slave.set(name, value)

        def transfer() -> None:
            values = [slaves[c.source[0]].get(c.source[1]) for c in connections]
            for c, value in zip(connections, values):
                slaves[c.sink[0]].set(c.sink[1], value)

        transfer()
        for slave in slaves.values():
            slave.fmu.exitInitializationMode()
        transfer()

        out = {(i, v): np.empty(n_steps) for i, names in record.items() for v in names}
        for k, (t, h) in enumerate(grid):
            for slave in slaves.values():
                slave.do_step(t, h)
            for (i, v), series in out.items():
                series[k] = slaves[i].get(v)
            transfer()
        for slave in slaves.values():
            slave.close()
        return out
    finally:
        shutil.rmtree(workdir, ignore_errors=True)


def max_abs_differences(actual: Results, expected: Results) -> dict[str, float]:
    """``{"instance.variable": max |actual - expected|}`` over the whole run."""
    return {f"{i}.{v}": float(np.max(np.abs(actual[i, v] - expected[i, v]))) for (i, v) in expected}


def sampled_names(system) -> set[str]:
    """The participants of a built system whose outputs cosim records in the row of the time they
    were computed (sampled controllers: docs/orchestrator.md, "Recording")."""
    return {name for name, p in system.participants.items() if getattr(p, "sampled_outputs", False)}


def after_each_step(frame, signal: str, sampled: set[str]) -> np.ndarray:
    """cosim's column ``signal`` as a third-party master (libcosim, Ecos, a plain fmpy loop) reads
    it after steps 1 .. N. cosim's row t_k holds a plant's outputs at t_k (the importers' value
    after step k) and a sampled controller's command computed at t_k (the importers' value after
    step k + 1, the step that computed it): rows 1 .. N, or rows 0 .. N - 1 for ``sampled``."""
    values = frame[signal].to_numpy()
    return values[:-1] if signal.split(".", 1)[0] in sampled else values[1:]
