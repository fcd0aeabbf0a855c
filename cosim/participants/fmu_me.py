"""The Model Exchange participant: an FMI 1.0 / 2.0 / 3.0 ME FMU with an integrator inside each
communication step.

A Model Exchange FMU offers equations, not a doStep: this participant integrates them with
SUNDIALS CVode (BDF, through fmpy's ``CVodeSolver``, the solver ``fmpy.simulate_fmu`` uses for
``fmi_type='ModelExchange'``) from one communication point to the next, and handles events as
the standard prescribes:

* **time events**: integration stops at the next event time the FMU announced;
* **state events**: CVode's root finding stops at a zero crossing of an event indicator;
* **step events**: ``completedIntegratorStep`` after every solver step, when the FMU needs it;
* **input events**: a discrete input (variability discrete, or an Integer, Boolean, String or
  Enumeration) that changes at a communication point is set in Event Mode.

An input that changes at a communication point makes the right-hand side discontinuous there
(the master holds inputs over a step), so the solver restarts from that point, as fmpy does at
the input events of its input tables.

At each event the FMU enters Event Mode, updates its discrete states until it needs no further
update (event iteration: ``fmi2NewDiscreteStates`` / ``fmi3UpdateDiscreteStates`` /
``fmiEventUpdate``), returns to Continuous Time Mode, and the solver restarts from the new states.
A request to terminate (``terminateSimulation``) ends the run at that time. Continuous inputs
are held over the communication step (the co-simulation semantics of the master).

Solver settings as fmpy's: relative tolerance = the run file's ``tolerance`` (else the
DefaultExperiment's, else 1e-5), absolute tolerance = relative x nominal, maximum step =
(stop - start) / 50, at most 500 internal steps per call.
"""

from __future__ import annotations

import ctypes
from math import isclose

import numpy as np

from cosim.errors import FMUError, TerminationRequested
from cosim.participants.fmu import FMUParticipant

DEFAULT_TOLERANCE = 1e-5  # fmpy's default relative tolerance of CVode


class _HeldInputs:
    """The solver's input hook: cosim sets the inputs at communication points and holds them."""

    def apply(self, *args, **kwargs) -> None:
        pass


class ModelExchangeParticipant(FMUParticipant):
    """A Model Exchange FMU, integrated by CVode between communication points (module docstring)."""

    interface = "model-exchange"

    def _call_labels(self) -> dict[str, str]:
        labels = super()._call_labels()
        fmi = "fmi" if self.fmi_version == 1 else f"fmi{self.fmi_version}"
        labels["do_step"] = f"CVode integration with {fmi} Model Exchange calls"
        return labels

    def _check_interface(self) -> None:
        if not self.info.has_model_exchange:
            raise FMUError(f"participant '{self.name}': {self.path.name} has no Model Exchange interface "
                           f"(it offers {' and '.join(self.info.interfaces)})")

    @property
    def _model_identifier(self) -> str:
        return self.info.me_model_identifier or self.info.model_identifier

    def _fmpy_class(self):
        from fmpy.fmi1 import FMU1Model
        from fmpy.fmi2 import FMU2Model
        from fmpy.fmi3 import FMU3Model

        return {1: FMU1Model, 2: FMU2Model, 3: FMU3Model}[self.fmi_version]

    def _instantiate_fmi12(self, collector, logging_on: bool) -> None:
        if self.fmi_version == 1:
            self._guard("fmi1InstantiateModel", self._fmu.instantiate, None, logging_on)
            return
        super()._instantiate_fmi12(collector, logging_on)

    # -- life cycle -----------------------------------------------------------------------------

    def setup(self, start_time: float, stop_time: float | None) -> None:
        self._start_time = start_time
        self._stop_time = stop_time
        if self.fmi_version != 1:
            super().setup(start_time, stop_time)
            return
        self._load()
        self._guard("fmi1SetTime", self._fmu.setTime, start_time)
        for phase in ("instantiated", "initialization"):
            self._apply_start_values(phase)
        self._bind_raw_functions()

    def _bind_raw_functions(self) -> None:
        self._component = self._fmu.component
        self._exchange.bind(self._fmu._functions, self._component, self._in_ptr, self._out_ptr)
        self._get = self._exchange.get
        self._discrete_inputs = [i for i, (_, _, _, _, element) in enumerate(self._exchange.in_map)
                                 if self.variables[element].variability != "continuous"
                                 or self.variables[element].type != "Real"]
        self._applied: list | None = None

    def start(self) -> None:
        fmu = self._fmu
        self._time = self._start_time
        tolerance = self.tolerance if self.tolerance is not None else DEFAULT_TOLERANCE
        if self.fmi_version == 1:
            converged, _, _, terminate, upcoming, next_time = self._guard(
                "fmi1Initialize", fmu.initialize, True, tolerance)
            self._next_event, self._next_event_time = upcoming, next_time
            if terminate:
                raise FMUError(f"participant '{self.name}': the FMU asked to terminate during initialisation")
            if not converged:
                self._event_iteration(initial=True)
        else:
            self._guard(f"fmi{self.fmi_version}ExitInitializationMode", fmu.exitInitializationMode)
            self._event_iteration(initial=True)
            self._guard(f"fmi{self.fmi_version}EnterContinuousTimeMode", fmu.enterContinuousTimeMode)
        self._initialized = True
        self._solver = self._make_solver(tolerance)
        self._applied = self._discrete_values()
        self._last_real = self.buffers.inputs.copy()

    def _make_solver(self, tolerance: float):
        from fmpy.sundials import CVodeSolver

        fmu, v = self._fmu, self.fmi_version
        span = (self._stop_time - self._start_time) if self._stop_time is not None else 1.0
        return CVodeSolver(
            nx=self.info.continuous_states, nz=self.info.event_indicators,
            get_x=fmu.getContinuousStates, set_x=fmu.setContinuousStates,
            get_dx=fmu.getContinuousStateDerivatives if v == 3 else fmu.getDerivatives,
            get_z=fmu.getEventIndicators,
            get_nominals=fmu.getNominalContinuousStates if v == 1 else fmu.getNominalsOfContinuousStates,
            set_time=fmu.setTime, input=_HeldInputs(), startTime=self._time, maxStep=span / 50.0,
            relativeTolerance=tolerance)

    # -- events ---------------------------------------------------------------------------------

    def _event_iteration(self, initial: bool = False) -> None:
        """Update the discrete states until the FMU needs no further update (Event Mode)."""
        fmu = self._fmu
        label = {1: "fmi1EventUpdate", 2: "fmi2NewDiscreteStates", 3: "fmi3UpdateDiscreteStates"}[self.fmi_version]
        for _ in range(10000):
            if self.fmi_version == 1:
                info = self._guard(label, fmu.eventUpdate)
                converged = info[0] not in (0, False, b"\x00")
                terminate, defined, next_time = info[3], info[4], info[5]
                again = not converged
            else:
                again, terminate, _, _, defined, next_time = self._guard(
                    label, fmu.newDiscreteStates if self.fmi_version == 2 else fmu.updateDiscreteStates)
            if terminate not in (0, False, b"\x00"):
                if initial:
                    raise FMUError(f"participant '{self.name}': the FMU asked to terminate during its initial "
                                   f"event update ({label})")
                raise TerminationRequested(self.name, label, self._time)
            self._next_event = defined not in (0, False, b"\x00")
            self._next_event_time = next_time
            if not again:
                return
        raise FMUError(f"participant '{self.name}': the event iteration at t = {self._time:g} s did not converge "
                       f"({label} asked for another update 10000 times)")

    def _handle_event(self) -> None:
        fmu = self._fmu
        if self.fmi_version > 1:
            self._guard(f"fmi{self.fmi_version}EnterEventMode", fmu.enterEventMode)
        self._event_iteration()
        if self.fmi_version > 1:
            self._guard(f"fmi{self.fmi_version}EnterContinuousTimeMode", fmu.enterContinuousTimeMode)
        self._solver.reset(self._time)

    # -- exchange and stepping ------------------------------------------------------------------

    def _discrete_values(self) -> list:
        buffers = self.buffers
        values = []
        for i in self._discrete_inputs:
            _, _, lane, index, _ = self._exchange.in_map[i]
            values.append(buffers.inputs[index] if lane == "real" else buffers.input_values[index])
        return values

    def set_inputs(self, values) -> None:
        buffer = self.buffers.inputs
        if values is not buffer:
            buffer[:] = values
        if not self._initialized:  # Initialization Mode: every input can be set
            self._exchange.set(self._raise)
            return
        current = self._discrete_values()
        if current != self._applied:  # an input event: discrete inputs change in Event Mode only
            fmu = self._fmu
            if self.fmi_version > 1:
                self._guard(f"fmi{self.fmi_version}EnterEventMode", fmu.enterEventMode)
            self._exchange.set(self._raise, self._time)
            self._event_iteration()
            if self.fmi_version > 1:
                self._guard(f"fmi{self.fmi_version}EnterContinuousTimeMode", fmu.enterContinuousTimeMode)
            self._solver.reset(self._time)
            self._applied = current
        else:
            changed = not np.array_equal(self.buffers.inputs, self._last_real)
            self._exchange.set(self._raise, self._time)
            if changed:
                self._solver.reset(self._time)  # a jump of a continuous input: restart the solver
        self._last_real = self.buffers.inputs.copy()

    def do_step(self, t: float, h: float) -> None:
        target = t + h
        fmu, solver = self._fmu, self._solver
        step_check = self.info.needs_completed_integrator_step
        while not (self._time > target or isclose(self._time, target, rel_tol=0, abs_tol=1e-12 * max(1.0, abs(target)))):
            stop = target
            time_event = False
            if self._next_event and self._next_event_time < target and not isclose(self._next_event_time, target):
                stop, time_event = self._next_event_time, True
            elif self._next_event and isclose(self._next_event_time, target):
                time_event = True
            try:
                state_event, _, self._time = solver.step(self._time, stop)
            except RuntimeError as exc:
                self._failed = True
                raise FMUError(f"participant '{self.name}': the solver failed at t = {self._time:g} s: {exc}") from exc
            self._guard(f"fmi{self.fmi_version}SetTime", fmu.setTime, self._time)
            step_event = False
            if step_check:
                step_event, terminate = self._completed_step()
                if terminate:
                    raise TerminationRequested(self.name, f"fmi{self.fmi_version}CompletedIntegratorStep", self._time)
            time_event = time_event and isclose(self._time, self._next_event_time)
            if state_event or time_event or step_event:
                self._handle_event()
        self._time = target

    def _completed_step(self) -> tuple[bool, bool]:
        fmu = self._fmu
        label = f"fmi{self.fmi_version}CompletedIntegratorStep"
        if self.fmi_version == 1:
            return bool(self._guard(label, fmu.completedIntegratorStep)), False
        event, terminate = self._guard(label, fmu.completedIntegratorStep)
        return bool(event), bool(terminate)

    def terminate(self) -> None:
        self._solver = None
        super().terminate()

    @property
    def states(self) -> list[float]:
        """The continuous states now (for tests and inspection)."""
        n = self.info.continuous_states
        x = (ctypes.c_double * max(n, 1))()
        self._fmu.getContinuousStates(x, n)
        return list(x)[:n]
