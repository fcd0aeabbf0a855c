"""The FMU participant: an FMI 2.0 or 3.0 Co-Simulation FMU driven through fmpy.

This is the only module that speaks FMI. It uses fmpy's ``FMU2Slave`` / ``FMU3Slave`` for
loading and life-cycle calls, and fmpy's raw C entry points with preallocated value-reference and
value arrays for the per-step calls (set inputs, ``doStep``, get outputs), so a step costs three
C calls and no allocation. Every status worse than Warning becomes a
:class:`cosim.errors.FMICallError` naming the participant, the FMI function and the status, with
the FMU's last error log messages attached.
"""

from __future__ import annotations

import ctypes
import logging
import shutil
import tempfile
from collections import deque
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from cosim.errors import FMICallError, FMUError
from cosim.master.participant import Buffers, Variable
from cosim.participants import fmu_pool
from cosim.participants.fmu_archive import FMUInfo, read_fmu_info, safe_extract

_STATUS = ["OK", "Warning", "Discard", "Error", "Fatal", "Pending"]
_SETTABLE_CAUSALITIES = {"parameter", "input", "structuralParameter"}

log = logging.getLogger("cosim.participants.fmu")


def status_name(fmi_version: int, status: int) -> str:
    """``fmi2Error`` style name of an FMI status code."""
    label = _STATUS[status] if 0 <= status < len(_STATUS) else f"<illegal status {status}>"
    return f"fmi{fmi_version}{label}"


def check_start_value(variable: Variable, value: Any) -> str | None:
    """Why ``value`` cannot be the start value of ``variable``, or None when it can."""
    if variable.causality not in _SETTABLE_CAUSALITIES and not (
            variable.causality == "local" and variable.variability != "constant"):
        return (f"'{variable.name}' has causality '{variable.causality}' and cannot be set "
                f"(only parameters and inputs can)")
    if variable.variability == "constant":
        return f"'{variable.name}' is a constant and cannot be set"
    kind = variable.type
    if kind == "Real" and (isinstance(value, bool) or not isinstance(value, (int, float))):
        return f"'{variable.name}' is Real; expected a number, got {value!r}"
    if kind in ("Integer", "Enumeration") and (isinstance(value, bool) or not isinstance(value, int)):
        return f"'{variable.name}' is {kind}; expected an integer, got {value!r}"
    if kind == "Boolean" and not isinstance(value, bool):
        return f"'{variable.name}' is Boolean; expected true or false, got {value!r}"
    if kind == "String" and not isinstance(value, str):
        return f"'{variable.name}' is String; expected a string, got {value!r}"
    return None


_ERROR_CATEGORIES = ("logStatusWarning", "logStatusDiscard", "logStatusError", "logStatusFatal")

# FMI 2 loggers are variadic, so fmpy formats messages in a native proxy that forwards to ONE
# process-wide Python function (the last one registered). cosim registers a single dispatcher
# and routes each message by the instance name the FMU passes with it (the participant name).
_FMI2_COLLECTORS: dict[str, _LogCollector] = {}
_FMI2_LOGGER = None


def _fmi2_dispatch(env, instance, status, category, message) -> None:
    name = (instance or b"").decode("utf-8", "replace")
    collector = _FMI2_COLLECTORS.get(name)
    if collector is not None:
        collector(status, category, message)
    else:
        log.getChild(name or "unknown").debug("%s", (message or b"").decode("utf-8", "replace"))


def _fmi2_logger():
    global _FMI2_LOGGER
    if _FMI2_LOGGER is None:
        from fmpy.fmi2 import fmi2CallbackLoggerTYPE

        _FMI2_LOGGER = fmi2CallbackLoggerTYPE(_fmi2_dispatch)
    return _FMI2_LOGGER


class _LogCollector:
    """Receives the FMU's log messages: forwards them to Python logging and keeps the last ones."""

    def __init__(self, name: str):
        self.name = name
        self.recent: deque[tuple[int, str, str]] = deque(maxlen=20)
        self.logger = log.getChild(name)

    def __call__(self, status: int, category: bytes | None, message: bytes | None) -> None:
        text = (message or b"").decode("utf-8", "replace")
        cat = (category or b"").decode("utf-8", "replace")
        self.recent.append((status, cat, text))
        # Errors travel with the FMICallError that follows them; log them below the default level.
        level = logging.INFO if status >= 3 else logging.WARNING if status >= 1 else logging.DEBUG
        self.logger.log(level, "[%s] %s", cat, text)

    def errors(self) -> str:
        texts = [text for status, _, text in self.recent if status >= 2]
        return "; ".join(texts[-3:])


class FMUParticipant:
    """An FMI 2.0 / 3.0 Co-Simulation FMU as a participant.

    Parameters
    ----------
    name : instance name used in connections and error messages.
    path : the .fmu file.
    start_values : parameter and start values applied before initialisation, by variable name.
    logging_on : pass ``loggingOn`` to the FMU (its messages go to the ``cosim.participants.fmu.<name>`` logger).
    """

    def __init__(self, name: str, path: Path | str, start_values: Mapping[str, Any] | None = None,
                 logging_on: bool = False, info: FMUInfo | None = None):
        self.name = name
        self.path = Path(path)
        self.info = info or read_fmu_info(self.path)
        self.variables: dict[str, Variable] = self.info.variables
        self.inputs = {n: v for n, v in self.variables.items() if v.causality == "input"}
        self.outputs = {n: v for n, v in self.variables.items() if v.causality == "output"}
        self.start_values = dict(start_values or {})
        self.logging_on = logging_on
        self._fmu = None
        self._unzip_dir: Path | None = None
        self._instantiated = False
        self._initialized = False
        self._log = _LogCollector(name)
        self._keepalive: dict[str, Any] = {"log_target": [self._log]}
        self._failed = False
        self.buffers = Buffers([], [])
        problems = [p for p in (self._start_value_problem(k, v) for k, v in self.start_values.items()) if p]
        if problems:
            raise FMUError(f"participant '{name}' ({self.path.name}): " + "; ".join(problems))

    # -- configuration --------------------------------------------------------------------------

    def _start_value_problem(self, name: str, value: Any) -> str | None:
        variable = self.variables.get(name)
        if variable is None:
            return f"no variable named '{name}'"
        return check_start_value(variable, value)

    def expose(self, inputs: Sequence[str], outputs: Sequence[str]) -> None:
        self.buffers = Buffers(inputs, outputs)
        vr = self.info.value_references
        self._in_vrs = (ctypes.c_uint * len(inputs))(*[vr[n] for n in inputs])
        self._out_vrs = (ctypes.c_uint * len(outputs))(*[vr[n] for n in outputs])
        self._in_all_real = all(self.variables[n].type == "Real" for n in inputs)
        self._out_all_real = all(self.variables[n].type == "Real" for n in outputs)
        if self.info.fmi_version == 3:
            float64 = {"Float64"}
            self._in_all_real &= all(self.info.fmi3_types[n] in float64 for n in inputs)
            self._out_all_real &= all(self.info.fmi3_types[n] in float64 for n in outputs)
        double_p = ctypes.POINTER(ctypes.c_double)
        self._in_ptr = self.buffers.inputs.ctypes.data_as(double_p)
        self._out_ptr = self.buffers.outputs.ctypes.data_as(double_p)

    # -- life cycle -----------------------------------------------------------------------------

    def _raise(self, function: str, status: int, time: float | None = None):
        self._failed = True
        raise FMICallError(self.name, function, status_name(self.info.fmi_version, status), time,
                           self._log.errors())

    def _guard(self, function: str, call, *args, time: float | None = None):
        """Run an fmpy wrapper call, translating fmpy's exceptions."""
        from fmpy.fmi1 import FMICallException

        try:
            return call(*args)
        except FMICallException as exc:
            self._failed = True
            status = getattr(exc, "status", 3)
            self._raise(getattr(exc, "function", function), status, time)
        except FMICallError:
            raise
        except Exception as exc:
            self._failed = True
            raise FMICallError(self.name, function, "exception", time, f"{exc} {self._log.errors()}".strip()) from exc

    def _load(self) -> None:
        """Unpack, load and instantiate the FMU (or take a pooled instance and reset it)."""
        from fmpy.fmi2 import FMU2Slave
        from fmpy.fmi3 import FMU3Slave

        pooled = fmu_pool.acquire(self._pool_key, self.name)
        if pooled is not None:
            self._fmu, self._unzip_dir, self._keepalive = pooled.fmu, pooled.unzip_dir, pooled.keepalive
            self._instantiated = True
            self._keepalive["log_target"][0] = self._log
            _FMI2_COLLECTORS[self.name] = self._log
            self._guard(f"fmi{self.info.fmi_version}Reset", self._fmu.reset)
            return
        self._unzip_dir = Path(tempfile.mkdtemp(prefix=f"cosim-{self.name}-"))
        safe_extract(self.path, self._unzip_dir)
        cls = FMU2Slave if self.info.fmi_version == 2 else FMU3Slave
        try:
            self._fmu = cls(guid=self.info.token, unzipDirectory=str(self._unzip_dir),
                            modelIdentifier=self.info.model_identifier, instanceName=self.name)
        except Exception as exc:
            raise FMUError(f"participant '{self.name}': cannot load {self.path}: {exc}") from exc
        self._instantiate()
        self._instantiated = True
        fmu_pool.note_loaded()

    def setup(self, start_time: float, stop_time: float | None) -> None:
        self._load()
        fmu = self._fmu
        if self.info.fmi_version == 2:
            self._guard("fmi2SetupExperiment", fmu.setupExperiment, None, start_time, stop_time)
            self._apply_start_values()
            self._guard("fmi2EnterInitializationMode", fmu.enterInitializationMode)
        else:
            self._apply_start_values()
            self._guard("fmi3EnterInitializationMode", fmu.enterInitializationMode, None, start_time, stop_time)
        self._bind_raw_functions()

    def _logging_categories(self) -> tuple[bool, list[str] | None]:
        """loggingOn and the categories to enable: all when asked, else only warnings/errors.

        With logging off an FMU may not report why a call failed, so when the FMU declares
        status categories (as ours do) they are switched on even if logging was not requested.
        """
        if self.logging_on:
            return True, None
        categories = [c for c in self.info.log_categories if c in _ERROR_CATEGORIES]
        return (True, categories) if categories else (False, None)

    def _instantiate(self) -> None:
        collector = self._log
        logging_on, categories = self._logging_categories()
        if self.info.fmi_version == 2:
            from fmpy import calloc, free
            from fmpy.fmi2 import (
                fmi2CallbackAllocateMemoryTYPE,
                fmi2CallbackFreeMemoryTYPE,
                fmi2CallbackFunctions,
            )

            callbacks = fmi2CallbackFunctions()
            callbacks.logger = _fmi2_logger()
            callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
            callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
            try:
                from fmpy.logging import addLoggerProxy
                addLoggerProxy(ctypes.byref(callbacks))  # formats the variadic C message
            except Exception:  # pragma: no cover - fmpy without its logging helper
                pass
            self._keepalive["callbacks"] = callbacks  # must outlive the instance
            _FMI2_COLLECTORS[self.name] = collector
            self._guard("fmi2Instantiate", self._fmu.instantiate, False, callbacks, logging_on)
        else:
            target = self._keepalive["log_target"]

            def log_message(env, status, category, message):
                target[0](status, category, message)  # the current owner (pooled instances move)

            self._guard("fmi3InstantiateCoSimulation", lambda: self._fmu.instantiate(
                visible=False, loggingOn=logging_on, logMessage=log_message))
        if categories:
            self._guard(f"fmi{self.info.fmi_version}SetDebugLogging", self._fmu.setDebugLogging, True, categories)

    def _apply_start_values(self) -> None:
        for name, value in self.start_values.items():
            self.set_value(name, value)

    def set_value(self, name: str, value: Any) -> None:
        """Set one variable by name (slow path: parameters, start values, tunables)."""
        variable = self.variables[name]
        vr = [self.info.value_references[name]]
        fmu = self._fmu
        if self.info.fmi_version == 2:
            setter = {"Real": fmu.setReal, "Integer": fmu.setInteger, "Enumeration": fmu.setInteger,
                      "Boolean": fmu.setBoolean, "String": fmu.setString}[variable.type]
            fname = {"Real": "fmi2SetReal", "Boolean": "fmi2SetBoolean",
                     "String": "fmi2SetString"}.get(variable.type, "fmi2SetInteger")
        else:
            kind = self.info.fmi3_types[name]
            setter = getattr(fmu, f"set{kind if kind != 'Enumeration' else 'Int64'}")
            fname = f"fmi3Set{kind}"
        if variable.type == "String":
            value = str(value)
        self._guard(fname, setter, vr, [value])

    def get_value(self, name: str) -> Any:
        """Read one variable by name (slow path, for tests and inspection)."""
        variable = self.variables[name]
        vr = [self.info.value_references[name]]
        fmu = self._fmu
        if self.info.fmi_version == 2:
            getter = {"Real": fmu.getReal, "Integer": fmu.getInteger, "Enumeration": fmu.getInteger,
                      "Boolean": fmu.getBoolean, "String": fmu.getString}[variable.type]
        else:
            kind = self.info.fmi3_types[name]
            getter = getattr(fmu, f"get{kind if kind != 'Enumeration' else 'Int64'}")
        return self._guard(f"fmi{self.info.fmi_version}Get{variable.type}", getter, vr)[0]

    def _bind_raw_functions(self) -> None:
        functions = self._fmu._functions
        self._component = self._fmu.component
        if self.info.fmi_version == 2:
            self._raw_set = functions["fmi2SetReal"]
            self._raw_get = functions["fmi2GetReal"]
            self._raw_step = functions["fmi2DoStep"]
        else:
            self._raw_set = functions["fmi3SetFloat64"]
            self._raw_get = functions["fmi3GetFloat64"]
            self._raw_step = functions["fmi3DoStep"]
            self._event_needed = ctypes.c_bool(False)
            self._terminate_flag = ctypes.c_bool(False)
            self._early_return = ctypes.c_bool(False)
            self._last_time = ctypes.c_double(0.0)
            self._step_refs = (ctypes.byref(self._event_needed), ctypes.byref(self._terminate_flag),
                               ctypes.byref(self._early_return), ctypes.byref(self._last_time))
        self._bind_exchange()

    def _bind_exchange(self) -> None:
        """Precompute the argument tuples of the per-step C calls (no work in the hot path)."""
        n_in, n_out = len(self.buffers.inputs), len(self.buffers.outputs)
        extra_in = (n_in,) if self.info.fmi_version == 3 else ()
        extra_out = (n_out,) if self.info.fmi_version == 3 else ()
        self._set_args = (self._component, self._in_vrs, n_in, self._in_ptr, *extra_in)
        self._get_args = (self._component, self._out_vrs, n_out, self._out_ptr, *extra_out)
        kind = "Real" if self.info.fmi_version == 2 else "Float64"
        self._set_name = f"fmi{self.info.fmi_version}Set{kind}"
        self._get_name = f"fmi{self.info.fmi_version}Get{kind}"
        self._fast_in = n_in > 0 and self._in_all_real
        self._fast_out = n_out > 0 and self._out_all_real

    def set_inputs(self, values: np.ndarray) -> None:
        buffer = self.buffers.inputs
        if values is not buffer:
            buffer[:] = values
        if self._fast_in:
            status = self._raw_set(*self._set_args)
            if status > 1:
                self._raise(self._set_name, status)
        elif len(buffer):
            for name, value in zip(self.buffers.input_names, buffer.tolist()):
                kind = self.variables[name].type
                self.set_value(name, bool(value) if kind == "Boolean" else
                               int(value) if kind in ("Integer", "Enumeration") else value)

    def get_outputs(self) -> np.ndarray:
        buffer = self.buffers.outputs
        if self._fast_out:
            status = self._raw_get(*self._get_args)
            if status > 1:
                self._raise(self._get_name, status)
        else:
            for i, name in enumerate(self.buffers.output_names):
                buffer[i] = float(self.get_value(name))
        return buffer

    def start(self) -> None:
        fname = f"fmi{self.info.fmi_version}ExitInitializationMode"
        self._guard(fname, self._fmu.exitInitializationMode)
        self._initialized = True

    def do_step(self, t: float, h: float) -> None:
        if self.info.fmi_version == 2:
            status = self._raw_step(self._component, t, h, 1)
            if status > 1:
                self._raise("fmi2DoStep", status, t)
        else:
            status = self._raw_step(self._component, t, h, True, *self._step_refs)
            if status > 1:
                self._raise("fmi3DoStep", status, t)
            if self._terminate_flag.value:
                raise FMICallError(self.name, "fmi3DoStep", "terminateSimulation requested", t,
                                   self._log.errors())

    @property
    def _pool_key(self) -> str:
        # an instance keeps the loggingOn it was instantiated with: part of what may be reused
        return f"{self.info.sha256}:{int(self.logging_on)}"

    def abandon(self) -> None:
        """The run failed: free this instance at terminate instead of keeping it for reuse."""
        self._failed = True

    def terminate(self) -> None:
        fmu, self._fmu = self._fmu, None
        pooled = False
        try:
            if fmu is not None and self._instantiated:
                if self._initialized:
                    try:
                        fmu.terminate()
                    except Exception as exc:  # already failed: keep the first error
                        self._failed = True
                        log.debug("participant %s: terminate failed: %s", self.name, exc)
                if not self._failed and self._unzip_dir is not None:
                    keep = fmu_pool.PooledFMU(fmu, self._unzip_dir, self._keepalive)
                    pooled = fmu_pool.release(self._pool_key, self.name, keep)
                if not pooled:
                    try:
                        fmu.freeInstance()
                    except Exception as exc:
                        log.debug("participant %s: freeInstance failed: %s", self.name, exc)
        finally:
            if _FMI2_COLLECTORS.get(self.name) is self._log:
                del _FMI2_COLLECTORS[self.name]
            self._instantiated = self._initialized = False
            if self._unzip_dir is not None and not pooled:
                shutil.rmtree(self._unzip_dir, ignore_errors=True)
            self._unzip_dir = None
