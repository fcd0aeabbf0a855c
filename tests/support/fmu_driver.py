"""Helpers for the FMU tests (no tests here): drive one of our built FMUs through fmpy's
FMU2Slave / FMU3Slave / FMU2Model / FMU3Model with every log message captured.

The same calls work for FMI 2.0 and 3.0, so tests parametrize over FMU files and stay short.
"""

from __future__ import annotations

import ctypes
import shutil
import tempfile
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import (
    FMU2Model,
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)
from fmpy.fmi3 import FMU3Model, FMU3Slave

PLANTS = ("VehicleLongitudinal", "BicycleLateral", "StepperActuator", "VehicleLongitudinalWheel", "BicycleNonlinear")
CONTINUOUS = ("VehicleLongitudinal", "BicycleLateral", "VehicleLongitudinalWheel", "BicycleNonlinear")
ALL_FMUS = tuple(f"{p}{suffix}" for p in PLANTS for suffix in ("", "-fmi3"))
CONTINUOUS_FMUS = tuple(f"{p}{suffix}" for p in CONTINUOUS for suffix in ("", "-fmi3"))

_EXTRACTED: dict[Path, str] = {}
_TEMP = tempfile.mkdtemp(prefix="cosim-fmu-tests-")


def extracted(path: Path) -> str:
    """The FMU extracted once per test session (the FMU must not change during the session)."""
    path = Path(path)
    if path not in _EXTRACTED:
        _EXTRACTED[path] = extract(str(path), unzipdir=str(Path(_TEMP) / path.stem))
    return _EXTRACTED[path]


class Plant:
    """One instance of an FMU, with its log messages in ``messages`` as (status, category, text).

    ``interface`` is "CoSimulation" or "ModelExchange"; ``logging_on`` is passed as loggingOn.
    """

    def __init__(self, path: Path, interface: str = "CoSimulation", logging_on: bool = True,
                 guid: str | None = None, fmpy_logger_proxy: bool = False):
        self.path = Path(path)
        self.md = read_model_description(str(path))
        self.version = 2 if self.md.fmiVersion == "2.0" else 3
        self.interface = interface
        self.variables = {v.name: v for v in self.md.modelVariables}
        self.messages: list[tuple[int, str, str]] = []
        cls = {(2, "CoSimulation"): FMU2Slave, (2, "ModelExchange"): FMU2Model,
               (3, "CoSimulation"): FMU3Slave, (3, "ModelExchange"): FMU3Model}[self.version, interface]
        self.fmu = cls(guid=guid or self.md.guid, unzipDirectory=extracted(path),
                       modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName="test")
        self._instantiate(logging_on, fmpy_logger_proxy)

    def _instantiate(self, logging_on: bool, proxy: bool) -> None:
        """FMI 2.0: fmpy's addLoggerProxy formats the variadic message, but it keeps one logger
        for the whole process (the instance registered last gets every instance's messages).
        Our FMUs pass a preformatted message with '%' escaped as '%%' and no variadic arguments,
        so by default the Python logger is registered directly and unescapes it."""
        if self.version == 2:
            from fmpy import calloc, free
            from fmpy.logging import addLoggerProxy

            def logger(env, name, status, category, message):
                text = message.decode() if proxy else message.decode().replace("%%", "%")
                self.messages.append((status, category.decode(), text))

            self._callbacks = fmi2CallbackFunctions()
            self._logger = fmi2CallbackLoggerTYPE(logger)
            self._callbacks.logger = self._logger
            self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
            self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
            if proxy:
                addLoggerProxy(ctypes.byref(self._callbacks))
            self.fmu.instantiate(callbacks=self._callbacks, loggingOn=logging_on)
        else:
            def log_message(env, status, category, message):
                self.messages.append((status, category.decode(), message.decode()))

            self.fmu.instantiate(loggingOn=logging_on, logMessage=log_message)

    # ---- life cycle ------------------------------------------------------------------------
    def enter_initialization(self, start_time: float = 0.0, stop_time: float | None = None) -> None:
        if self.version == 2:
            self.fmu.setupExperiment(startTime=start_time, stopTime=stop_time)
            self.fmu.enterInitializationMode()
        else:
            self.fmu.enterInitializationMode(startTime=start_time, stopTime=stop_time)

    def initialize(
        self, start_time: float = 0.0, stop_time: float | None = None, **start_values
    ) -> "Plant":
        """Set start values (in Instantiated), run initialization and, for ME, enter continuous time."""
        self.set(**start_values)
        self.enter_initialization(start_time, stop_time)
        self.fmu.exitInitializationMode()
        if self.interface == "ModelExchange":
            if self.version == 2:
                self.fmu.newDiscreteStates()
            else:
                self.fmu.updateDiscreteStates()
            self.fmu.enterContinuousTimeMode()
        return self

    def free(self) -> None:
        self.fmu.freeInstance()

    def __enter__(self) -> "Plant":
        return self

    def __exit__(self, *exc) -> None:
        self.free()

    # ---- values ----------------------------------------------------------------------------
    def vr(self, name: str) -> int:
        return self.variables[name].valueReference

    def set(self, **values) -> None:
        for name, value in values.items():
            var = self.variables[name]
            if var.type in ("Real", "Float64"):
                (self.fmu.setReal if self.version == 2 else self.fmu.setFloat64)(
                    [var.valueReference], [value]
                )
            else:
                (self.fmu.setInteger if self.version == 2 else self.fmu.setInt32)(
                    [var.valueReference], [value]
                )

    def get(self, *names: str) -> list[float]:
        out = []
        for name in names:
            var = self.variables[name]
            if var.type in ("Real", "Float64"):
                out += (self.fmu.getReal if self.version == 2 else self.fmu.getFloat64)(
                    [var.valueReference]
                )
            else:
                out += (self.fmu.getInteger if self.version == 2 else self.fmu.getInt32)(
                    [var.valueReference]
                )
        return out

    # ---- Model Exchange --------------------------------------------------------------------
    @property
    def nx(self) -> int:
        return self.md.numberOfContinuousStates

    def get_states(self) -> np.ndarray:
        x = (ctypes.c_double * self.nx)()
        self.fmu.getContinuousStates(x, self.nx)
        return np.array(x[:])

    def set_states(self, x) -> None:
        self.fmu.setContinuousStates((ctypes.c_double * self.nx)(*x), self.nx)

    def get_derivatives(self) -> np.ndarray:
        dx = (ctypes.c_double * self.nx)()
        (self.fmu.getDerivatives if self.version == 2 else self.fmu.getContinuousStateDerivatives)(dx, self.nx)
        return np.array(dx[:])

    # ---- Co-Simulation ---------------------------------------------------------------------
    def do_step(self, t: float, h: float) -> None:
        self.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)

    def run(self, t0: float, h: float, n: int, outputs: tuple[str, ...], inputs=None) -> np.ndarray:
        """n steps of size h from t0 (time computed as t0 + k h); ``inputs(t) -> dict`` is applied
        before each step. Returns the outputs after each step, shape (n, len(outputs))."""
        rows = []
        for k in range(n):
            t = t0 + k * h
            if inputs is not None:
                self.set(**inputs(t))
            self.do_step(t, h)
            rows.append(self.get(*outputs))
        return np.array(rows)

    def text(self) -> str:
        return "\n".join(m for _, _, m in self.messages)


def cleanup() -> None:  # pragma: no cover - called at interpreter exit
    shutil.rmtree(_TEMP, ignore_errors=True)


import atexit  # noqa: E402

atexit.register(cleanup)
