"""The FMU participant: an FMI 1.0, 2.0 or 3.0 Co-Simulation FMU driven through fmpy.

This module and its Model Exchange sibling (:mod:`cosim.participants.fmu_me`) are the only ones
that speak FMI. They use fmpy's ``FMU1Slave`` / ``FMU2Slave`` / ``FMU3Slave`` (and ``*Model``)
for loading and life-cycle calls, and fmpy's raw C entry points with preallocated buffers for the
per-step calls (:mod:`cosim.participants.fmu_exchange`: one get / set per FMI type, a single
call for scalar Float64 outputs). Every status worse than Warning becomes a
:class:`cosim.errors.FMICallError` naming the participant, the FMI function and the status, with
the FMU's last error log messages attached. A request of the FMU to end the simulation (FMI 2.0
``fmi2Discard`` with ``fmi2Terminated``, FMI 3.0 ``terminateSimulation``) is not an error: it is
raised as :class:`cosim.errors.TerminationRequested` and the run ends there.

Start values are set in the state the FMI standard allows for them
(:func:`cosim.participants.fmi_rules.start_phase`): structural parameters in Configuration Mode
(FMI 3.0, before the array sizes are known), inputs in Initialization Mode, all others before it.
"""

from __future__ import annotations

import ctypes
import logging
import os
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from cosim.documents import scratch
from cosim.errors import FMICallError, FMUError, TerminationRequested
from cosim.master import exits
from cosim.master.calls import callback, foreign_code_folder, foreign_package, label_calls
from cosim.master.participant import Buffers, Variable
from cosim.participants import fmu_pool
from cosim.participants.exit_hook import redirect_exits
from cosim.participants.fmi_rules import start_phase
from cosim.participants.fmu_archive import FMUInfo, read_fmu_info, safe_extract
from cosim.participants.fmu_exchange import Exchange, function_name
from cosim.participants.fmu_logging import (
    ERROR_CATEGORIES,
    FMI2_COLLECTORS,
    LogCollector,
    fmi2_logger,
    status_name,
)
from cosim.participants.fmu_variables import Layout, array_values
from cosim.participants.start_values import enumeration_items, start_value_problems

log = logging.getLogger("cosim.participants.fmu")

_FMI2_LAST_SUCCESSFUL_TIME = 2  # fmi2StatusKind fmi2LastSuccessfulTime
_FMI2_TERMINATED = 3  # fmi2StatusKind fmi2Terminated (FMI 1.0 has no such status kind)
_DISCARD = 2


exits.at_end(scratch.remove_all)  # an exit() inside an FMU ends the process without atexit


def _mark_embedded_python(unzip_dir: Path) -> None:
    """Python code that runs inside this FMU's calls, where the run guard raises nothing
    (:func:`cosim.master.calls.in_foreign_code`), if it has any (Python files in resources/, as a
    PythonFMU's slave is): its extraction folder and, once, the pythonfmu package such a slave
    imports."""
    if not any((unzip_dir / "resources").rglob("*.py")):
        return  # a binary only: nothing of it is Python
    foreign_code_folder(unzip_dir)
    if not _PYTHONFMU_MARKED:
        import importlib.util

        spec = importlib.util.find_spec("pythonfmu")
        if spec is not None and spec.submodule_search_locations:
            for folder in spec.submodule_search_locations:
                foreign_package(folder)
        _PYTHONFMU_MARKED.append(True)


_PYTHONFMU_MARKED: list[bool] = []


class FMUParticipant:
    """An FMI 1.0 / 2.0 / 3.0 Co-Simulation FMU as a participant.

    Parameters
    ----------
    name : instance name used in connections and error messages.
    path : the .fmu file.
    start_values : parameter and start values applied before initialisation, by variable name
        (an array by its name with a list, or an element ``A[1,2]``).
    logging_on : pass ``loggingOn`` to the FMU (its messages go to the ``cosim.participants.fmu.<name>`` logger).
    tolerance : relative tolerance passed to the FMU (setupExperiment / enterInitializationMode);
        default: the DefaultExperiment's, if it declares one.
    """

    interface = "co-simulation"

    def __init__(self, name: str, path: Path | str, start_values: Mapping[str, Any] | None = None,
                 logging_on: bool = False, info: FMUInfo | None = None, tolerance: float | None = None):
        self.name = name
        self.path = Path(path)
        self.info = info or read_fmu_info(self.path)
        self._check_interface()
        self.start_values = enumeration_items(self.info, start_values or {})
        problems = start_value_problems(self.info, self.start_values)
        if problems:
            raise FMUError(f"participant '{name}' ({self.path.name}): " + "; ".join(problems.values()))
        structural = {k: int(v) for k, v in self.start_values.items() if k in self.info.model_variables
                      and self.info.model_variables[k].causality == "structuralParameter"}
        self.layout = Layout(self.info.model_variables, structural)
        self.variables: dict[str, Variable] = self.layout.variables
        self.arrays = self.layout.arrays
        self.inputs = {n: v for n, v in self.variables.items() if v.causality == "input"}
        self.outputs = {n: v for n, v in self.variables.items() if v.causality == "output"}
        self.tolerance = tolerance if tolerance is not None else self.info.default_tolerance
        self.logging_on = logging_on
        self._fmu = None
        self._unzip_dir: Path | None = None
        self._instantiated = False
        self._initialized = False
        self._log = LogCollector(name)
        self._keepalive: dict[str, Any] = {"log_target": [self._log]}
        self._failed = False
        self.buffers = Buffers([], [])
        self._exchange: Exchange | None = None
        label_calls(self, name, self._call_labels())

    def _call_labels(self) -> dict[str, str]:
        """What each participant method calls in the FMU, as named in tracebacks and timeouts."""
        fmi = "fmi" if self.fmi_version == 1 else f"fmi{self.fmi_version}"
        real = {1: "SetReal", 2: "SetReal", 3: "SetFloat64"}[self.fmi_version]
        v1 = self.fmi_version == 1
        instantiate = {1: "fmiInstantiateSlave", 2: "fmi2Instantiate", 3: "fmi3InstantiateCoSimulation"}
        return {"_load": instantiate[self.fmi_version],
                "setup": "fmiSetReal (start values)" if v1 else
                         f"{fmi}{'SetupExperiment / ' if self.fmi_version == 2 else ''}EnterInitializationMode",
                "_apply_start_values": f"{fmi}Set* (start values)", "_setup_experiment": "fmi2SetupExperiment",
                "_enter_initialization": f"{fmi}EnterInitializationMode",
                "set_inputs": f"{fmi}{real} (inputs)", "get_outputs": f"{fmi}{real.replace('Set', 'Get')} (outputs)",
                "start": "fmiInitializeSlave" if v1 else f"{fmi}ExitInitializationMode",
                "do_step": f"{fmi}DoStep", "_terminate_instance": "fmiTerminateSlave" if v1 else f"{fmi}Terminate",
                "_free_instance": "fmiFreeSlaveInstance" if v1 else f"{fmi}FreeInstance"}

    def _check_interface(self) -> None:
        if not self.info.has_co_simulation:
            raise FMUError(f"participant '{self.name}': {self.path.name} offers Model Exchange only; run it with "
                           f"'interface: model-exchange' (cosim then integrates it)")

    @property
    def sampled_outputs(self) -> bool:
        """A sampled controller by cosim's annotation: its outputs after doStep(t_k, h) are computed
        from the inputs at t_k, and the recorder shows them in the row of t_k."""
        return self.info.sampled_outputs

    @property
    def fmi_version(self) -> int:
        return self.info.fmi_version

    # -- configuration --------------------------------------------------------------------------

    def expose(self, inputs: Sequence[str], outputs: Sequence[str]) -> None:
        kinds_in = {n: self.variables[n].type for n in inputs}
        kinds_out = {n: self.variables[n].type for n in outputs}
        self.buffers = Buffers(inputs, outputs, kinds_in, kinds_out)
        starts = {element: value for element, value in self._element_starts().items()
                  if self.variables[element].causality == "input"}
        self._exchange = Exchange(self.name, self.layout, self.buffers, self.fmi_version, starts)
        double_p = ctypes.POINTER(ctypes.c_double)
        self._in_ptr = self.buffers.inputs.ctypes.data_as(double_p)
        self._out_ptr = self.buffers.outputs.ctypes.data_as(double_p)

    def _element_starts(self) -> dict[str, Any]:
        """The run's start values per element (an array value spread over its elements)."""
        result = {}
        for name, value in self.start_values.items():
            mv = self.info.model_variables.get(name)
            if mv is not None and mv.is_array:
                for element, v in zip(self.layout.arrays[name], array_values(mv, self.layout.shapes[name], value)):
                    result[element] = v
            elif name in self.variables:
                result[name] = value
        return result

    # -- life cycle -----------------------------------------------------------------------------

    def _raise(self, function: str, status: int, time: float | None = None):
        self._failed = True
        raise FMICallError(self.name, function, status_name(self.fmi_version, status), time,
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

    def _fmpy_class(self):
        from fmpy.fmi1 import FMU1Slave
        from fmpy.fmi2 import FMU2Slave
        from fmpy.fmi3 import FMU3Slave

        return {1: FMU1Slave, 2: FMU2Slave, 3: FMU3Slave}[self.fmi_version]

    @property
    def _model_identifier(self) -> str:
        return self.info.model_identifier

    def _load(self) -> None:
        """Unpack, load and instantiate the FMU (or take a pooled instance and reset it)."""
        pooled = fmu_pool.acquire(self._pool_key, self.name)
        if pooled is not None:
            self._fmu, self._unzip_dir, self._keepalive = pooled.fmu, pooled.unzip_dir, pooled.keepalive
            self._instantiated = True
            self._keepalive["log_target"][0] = self._log
            FMI2_COLLECTORS[self.name] = self._log
            self._guard(f"fmi{self.fmi_version}Reset", self._fmu.reset)
            return
        try:
            self._unzip_dir = scratch.temporary_folder(f"cosim-{self.name}-")  # removed however the run ends
            safe_extract(self.path, self._unzip_dir)
        except OSError as exc:  # a full or read-only temporary folder
            raise FMUError(f"participant '{self.name}': cannot unpack {self.path.name} into "
                           f"{self._unzip_dir or tempfile.gettempdir()}: {exc.strerror or exc}") from None
        _mark_embedded_python(self._unzip_dir)
        self._fmu = self._load_library()
        redirect_exits(self._fmu.dll)  # an exit() inside the FMU never looks like success
        self._instantiate()
        self._instantiated = True
        fmu_pool.note_loaded()

    def _load_library(self):
        """fmpy's FMU object over the extracted binary. fmpy changes the working folder to the
        binary's while it loads it, and does not change it back when the load fails: it is
        restored here, whatever happens (else relative paths, results included, would point
        into the extraction folder, which is removed next)."""
        cls = self._fmpy_class()
        cwd = os.getcwd()
        try:
            return cls(guid=self.info.token, unzipDirectory=str(self._unzip_dir),
                       modelIdentifier=self._model_identifier, instanceName=self.name)
        except Exception as exc:
            raise FMUError(f"participant '{self.name}': cannot load {self.path}: {exc}") from exc
        finally:
            os.chdir(cwd)

    def setup(self, start_time: float, stop_time: float | None) -> None:
        self._load()
        self._apply_start_values("configuration")
        if self.fmi_version == 1:
            self._apply_start_values("instantiated")
            self._apply_start_values("initialization")
            self._start_stop = (start_time, stop_time)  # FMI 1.0 initialises in one call, at start()
        elif self.fmi_version == 2:
            self._setup_experiment(start_time, stop_time)
            self._apply_start_values("instantiated")
            self._enter_initialization(start_time, stop_time)
            self._apply_start_values("initialization")
        else:
            self._apply_start_values("instantiated")
            self._enter_initialization(start_time, stop_time)
            self._apply_start_values("initialization")
        self._bind_raw_functions()

    def _setup_experiment(self, start_time: float, stop_time: float | None) -> None:
        self._guard("fmi2SetupExperiment", self._fmu.setupExperiment, self.tolerance, start_time, stop_time)

    def _enter_initialization(self, start_time: float, stop_time: float | None) -> None:
        if self.fmi_version == 2:
            self._guard("fmi2EnterInitializationMode", self._fmu.enterInitializationMode)
        else:
            self._guard("fmi3EnterInitializationMode", self._fmu.enterInitializationMode, self.tolerance,
                        start_time, stop_time)

    def _logging_categories(self) -> tuple[bool, list[str] | None]:
        """loggingOn and the categories to enable: all when asked, else only warnings/errors.

        With logging off an FMU may not report why a call failed, so when the FMU declares
        status categories (as ours do) they are switched on even if logging was not requested.
        """
        if self.logging_on:
            return True, None
        categories = [c for c in self.info.log_categories if c in ERROR_CATEGORIES]
        return (True, categories) if categories else (False, None)

    def _instantiate(self) -> None:
        collector = self._log
        logging_on, categories = self._logging_categories()
        if self.fmi_version in (1, 2):
            self._instantiate_fmi12(collector, logging_on)
        else:
            target = self._keepalive["log_target"]

            @callback
            def log_message(env, status, category, message):
                target[0](status, category, message)  # the current owner (pooled instances move)

            self._guard("fmi3Instantiate", lambda: self._instantiate_fmi3(logging_on, log_message))
        if categories and self.fmi_version > 1:
            self._guard(f"fmi{self.fmi_version}SetDebugLogging", self._fmu.setDebugLogging, True, categories)

    def _instantiate_fmi3(self, logging_on: bool, log_message) -> None:
        self._fmu.instantiate(visible=False, loggingOn=logging_on, logMessage=log_message)

    def _instantiate_fmi12(self, collector: LogCollector, logging_on: bool) -> None:
        from fmpy import calloc, free

        if self.fmi_version == 1:
            from fmpy.fmi1 import printLogMessage

            callback(printLogMessage)  # fmpy's FMI 1.0 logger, which the FMU calls back
            self._guard("fmi1InstantiateSlave", self._fmu.instantiate, "application/x-fmu-sharedlibrary", 0.0,
                        False, False, None, logging_on)
            return
        from fmpy.fmi2 import (
            fmi2CallbackAllocateMemoryTYPE,
            fmi2CallbackFreeMemoryTYPE,
            fmi2CallbackFunctions,
        )

        callbacks = fmi2CallbackFunctions()
        callbacks.logger = fmi2_logger()
        callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        try:
            from fmpy.logging import addLoggerProxy
            addLoggerProxy(ctypes.byref(callbacks))  # formats the variadic C message
        except Exception:  # pragma: no cover - fmpy without its logging helper
            pass
        self._keepalive["callbacks"] = callbacks  # must outlive the instance
        FMI2_COLLECTORS[self.name] = collector
        self._instantiate_fmi2(callbacks, logging_on)

    def _instantiate_fmi2(self, callbacks, logging_on: bool) -> None:
        self._guard("fmi2Instantiate", self._fmu.instantiate, False, callbacks, logging_on)

    def _apply_start_values(self, phase: str) -> None:
        pending = {name: value for name, value in self.start_values.items()
                   if start_phase(self._causality_of(name)) == phase}
        if not pending:
            return
        configure = phase == "configuration" and self.fmi_version == 3
        if configure:
            self._guard("fmi3EnterConfigurationMode", self._fmu.enterConfigurationMode)
        for name, value in pending.items():
            self.set_value(name, value)
        if configure:
            self._guard("fmi3ExitConfigurationMode", self._fmu.exitConfigurationMode)

    def _causality_of(self, name: str) -> str:
        mv = self.info.model_variables.get(name)
        return mv.causality if mv is not None else self.variables[name].causality

    def set_value(self, name: str, value: Any) -> None:
        """Set one variable by name: a scalar, a whole array (list) or one element ``A[1,2]``
        (slow path: parameters, start values, tunables)."""
        mv = self.info.model_variables.get(name)
        if mv is None:  # an element of an array: set the whole array with that element changed
            base, flat = self.layout.element_of[name]
            mv = self.info.model_variables[base]
            values = list(self.get_value(base)) if self._initialized else [
                self.variables[e].start for e in self.layout.arrays[base]]
            values[flat] = value
            name, value = base, values
        values = array_values(mv, self.layout.shapes[mv.name], value) if mv.is_array else [value]
        self._call_typed("Set", mv, values)

    def get_value(self, name: str) -> Any:
        """Read one variable by name (a list for an array); slow path, for tests and inspection."""
        mv = self.info.model_variables.get(name)
        if mv is None:
            base, flat = self.layout.element_of[name]
            return self.get_value(base)[flat]
        values = self._call_typed("Get", mv, None)
        return values if mv.is_array else values[0]

    def _call_typed(self, verb: str, mv, values: list | None):
        """One get or set of one model variable through a one-variable exchange group."""
        from cosim.participants.fmu_exchange import Group

        group = Group(mv.fmi_type, [mv], [self.layout.size_of(mv.name)], self.fmi_version)
        if values is not None:
            for i, value in enumerate(values):
                problem = group.write(i, value)
                if problem:
                    raise FMUError(f"participant '{self.name}': {mv.name}: {problem}")
        fname = function_name(self.fmi_version, mv.fmi_type, verb)
        fn = self._fmu._functions[fname]
        if self.fmi_version < 3:
            args = (self._fmu.component, group.vrs, group.n_vr, group.values)
        elif group.kind == "Binary":
            args = (self._fmu.component, group.vrs, group.n_vr, group.sizes, group.values, group.n)
        else:
            args = (self._fmu.component, group.vrs, group.n_vr, group.values, group.n)
        status = fn(*args)
        if status > 1:
            self._raise(fname, status)
        if verb == "Get":
            return [group.read(i) for i in range(group.n)]
        return None

    def _bind_raw_functions(self) -> None:
        functions = self._fmu._functions
        self._component = self._fmu.component
        self._raw_step = functions[f"fmi{self.fmi_version}DoStep"]
        if self._raw_step.restype is not ctypes.c_int:  # fmpy declares fmi1DoStep as returning a string
            self._raw_step.restype = ctypes.c_int
        if self.fmi_version == 3:
            self._event_needed = ctypes.c_bool(False)
            self._terminate_flag = ctypes.c_bool(False)
            self._early_return = ctypes.c_bool(False)
            self._last_time = ctypes.c_double(0.0)
            self._step_refs = (ctypes.byref(self._event_needed), ctypes.byref(self._terminate_flag),
                               ctypes.byref(self._early_return), ctypes.byref(self._last_time))
        self._exchange.bind(functions, self._component, self._in_ptr, self._out_ptr)
        self._set = self._exchange.set
        self._get = self._exchange.get

    def set_inputs(self, values: np.ndarray) -> None:
        buffer = self.buffers.inputs
        if values is not buffer:
            buffer[:] = values
        self._set(self._raise)

    def get_outputs(self) -> np.ndarray:
        self._get(self._raise)
        return self.buffers.outputs

    def start(self) -> None:
        if self.fmi_version == 1:
            start, stop = self._start_stop
            self._guard("fmi1InitializeSlave", self._fmu.initialize, start, stop)
        else:
            self._guard(f"fmi{self.fmi_version}ExitInitializationMode", self._fmu.exitInitializationMode)
        self._initialized = True

    def do_step(self, t: float, h: float) -> None:
        if self.fmi_version == 3:
            status = self._raw_step(self._component, t, h, True, *self._step_refs)
            if status > 1:
                self._raise("fmi3DoStep", status, t)
            if self._terminate_flag.value:
                raise TerminationRequested(self.name, "fmi3DoStep", self._last_time.value)
            return
        errors = self._log.error_count
        status = self._raw_step(self._component, t, h, 1)
        if status == _DISCARD:
            self._discarded(t, errors)
        elif status > 1:
            self._raise(f"fmi{self.fmi_version}DoStep", status, t)

    def compiled_unit(self):
        """This FMU's part in the compiled stepping loop (:mod:`cosim.master.compiled`), or None
        when the loop cannot step it (FMI 1.0, a String or Binary variable exposed)."""
        from cosim.master.compiled import CALL_DO_STEP, CALL_GET, CALL_SET, CompiledUnit

        if self.interface != "co-simulation" or self.fmi_version not in (2, 3) or self._exchange is None:
            return None
        functions = self._fmu._functions
        plan = self._exchange.compiled_calls(functions)
        if plan is None:
            return None
        set_calls, get_calls, in_map, out_map, value_slots = plan
        address = lambda ref: ctypes.cast(ref, ctypes.c_void_p).value  # noqa: E731
        flags = tuple(ctypes.addressof(flag) for flag in (self._event_needed, self._terminate_flag, self._early_return,
                                                          self._last_time)) if self.fmi_version == 3 else (0, 0, 0, 0)
        labels = self._call_labels()
        self._errors_mark = self._log.error_count

        def fail(call: int, group: int, status: int, t: float) -> None:
            if call == CALL_DO_STEP:
                self._raise(f"fmi{self.fmi_version}DoStep", status, t)
            self._raise(self._exchange.call_name("Set" if call == CALL_SET else "Get", group), status)

        def overrun(group: int) -> None:
            raise self._exchange.overrun_error(group)

        def terminated() -> None:
            raise TerminationRequested(self.name, "fmi3DoStep", self._last_time.value)

        def mark() -> None:
            self._errors_mark = self._log.error_count

        return CompiledUnit(
            self.fmi_version, self._component.value if hasattr(self._component, "value") else self._component,
            address(self._raw_step), flags, set_calls, get_calls, in_map, out_map, value_slots, fail,
            lambda t: self._discarded(t, self._errors_mark), terminated, overrun,
            self._exchange.read_values if value_slots else None, mark,
            {CALL_SET: labels["set_inputs"], CALL_DO_STEP: labels["do_step"], CALL_GET: labels["get_outputs"]})

    def _discarded(self, t: float, errors_before: int) -> None:
        """doStep returned Discard: a request to terminate (fmi2Terminated), else an error. A
        request that comes with messages of status Error (pythonfmu reports a failed step so) is
        a failure, not a clean end."""
        v = self.fmi_version
        if v == 1:  # FMI 1.0 cannot ask to terminate: a discarded step is a failed step
            self._raise("fmi1DoStep", _DISCARD, t)
        terminated, last = ctypes.c_int(0), ctypes.c_double(t)
        functions = self._fmu._functions
        status = functions[f"fmi{v}GetBooleanStatus"](self._component, _FMI2_TERMINATED, ctypes.byref(terminated))
        asked = status <= 1 and terminated.value not in (0, b"\x00")
        if asked and self._log.error_count == errors_before:
            functions[f"fmi{v}GetRealStatus"](self._component, _FMI2_LAST_SUCCESSFUL_TIME, ctypes.byref(last))
            raise TerminationRequested(self.name, f"fmi{v}DoStep", last.value)
        self._raise(f"fmi{v}DoStep", _DISCARD, t)

    @property
    def _pool_key(self) -> str:
        # an instance keeps the loggingOn it was instantiated with: part of what may be reused
        return f"{self.info.sha256}:{self.interface}:{int(self.logging_on)}"

    # -- FMU state (loops: iterate) ----------------------------------------------------------------

    def state_problem(self) -> str | None:
        """Why this participant cannot save and restore its state (None when it can)."""
        if self.fmi_version == 1:
            return "FMI 1.0 has no FMU state functions"
        if self.interface != "co-simulation":
            return "a Model Exchange participant's solver state is not saved with the FMU state"
        if not self.info.can_get_set_state:
            return f"{self.path.name} does not declare canGetAndSetFMUstate"
        return None

    def save_state(self):
        """The FMU's state now (fmi2GetFMUstate / fmi3GetFMUState); give it back to free_state."""
        if self.fmi_version == 2:
            return self._guard("fmi2GetFMUstate", self._fmu.getFMUstate)
        return self._guard("fmi3GetFMUState", self._fmu.getFMUState)

    def restore_state(self, state) -> None:
        if self.fmi_version == 2:
            self._guard("fmi2SetFMUstate", self._fmu.setFMUstate, state)
        else:
            self._guard("fmi3SetFMUState", self._fmu.setFMUState, state)

    def free_state(self, state) -> None:
        if self._fmu is None:
            return
        if self.fmi_version == 2:
            self._guard("fmi2FreeFMUstate", self._fmu.freeFMUstate, state)
        else:
            self._guard("fmi3FreeFMUState", self._fmu.freeFMUState, state)

    def discard_files(self) -> None:
        """Remove the extraction folder without calling into the FMU (a hard stop: the FMU may
        be stuck in a call, and the process ends next), and those of the process' FMU pool."""
        if self._unzip_dir is not None:
            foreign_code_folder(self._unzip_dir, inside=False)
            scratch.remove(self._unzip_dir)
        fmu_pool.discard_files()

    def abandon(self) -> None:
        """The run failed: free this instance at terminate instead of keeping it for reuse."""
        self._failed = True

    def _terminate_instance(self, fmu) -> None:
        try:
            fmu.terminate()
        except Exception as exc:  # already failed: keep the first error
            self._failed = True
            log.debug("participant %s: terminate failed: %s", self.name, exc)

    def _free_instance(self, fmu) -> None:
        try:
            fmu.freeInstance()
        except Exception as exc:
            log.debug("participant %s: freeInstance failed: %s", self.name, exc)

    def terminate(self) -> None:
        fmu, self._fmu = self._fmu, None
        pooled = False
        try:
            if fmu is not None and self._instantiated:
                if self._initialized:
                    self._terminate_instance(fmu)
                if not self._failed and self._unzip_dir is not None and self.fmi_version > 1:
                    keep = fmu_pool.PooledFMU(fmu, self._unzip_dir, self._keepalive)
                    pooled = fmu_pool.release(self._pool_key, self.name, keep)
                if not pooled:
                    self._free_instance(fmu)
        finally:
            if FMI2_COLLECTORS.get(self.name) is self._log:
                del FMI2_COLLECTORS[self.name]
            self._instantiated = self._initialized = False
            if self._unzip_dir is not None and not pooled:
                foreign_code_folder(self._unzip_dir, inside=False)
                scratch.remove(self._unzip_dir)
            self._unzip_dir = None
