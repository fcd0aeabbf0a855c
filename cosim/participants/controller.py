"""The controller participant: a Python controller from ``controllers/`` in a co-simulation.

The controller is sampled: at each of its steps ``do_step(t, h)`` it calls
``controller.step(t, inputs)`` with the input values at ``t`` and publishes the outputs, which
then hold over ``[t, t + h)``. Its outputs therefore depend directly on its inputs (a
direct-feedthrough participant): under Gauss-Seidel ordering it runs before the plant it
drives, so ``u_k`` computed from ``y(t_k)`` is applied on ``[t_k, t_k+1)`` with no delay; under
Jacobi ordering every connection adds one communication step of delay (as in libcosim).
Before the first step the outputs hold each signal's ``start`` value.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from cosim.errors import ControllerError
from cosim.master.calls import label_calls
from cosim.master.participant import Buffers, Variable


class ControllerParticipant:
    """Wraps an object following :class:`controllers.base.Controller`."""

    outputs_computed_in_step = True  # u_k computed in the step from t_k holds on [t_k, t_k+1)
    sampled_outputs = True  # recorded in the row of t_k (docs/orchestrator.md, "Recording")

    def __init__(self, name: str, controller, registered_name: str = ""):
        self.name = name
        self.controller = controller
        self.registered_name = registered_name
        self.step_size = float(controller.sample_period)
        input_names = tuple(s.name for s in controller.inputs)
        self.inputs = {s.name: Variable(s.name, "input", "Real", s.unit, s.description, s.start)
                       for s in controller.inputs}
        self.outputs = {s.name: Variable(s.name, "output", "Real", s.unit, s.description, s.start,
                                         "discrete", input_names) for s in controller.outputs}
        self.buffers = Buffers([], [])
        what = registered_name or type(controller).__name__
        label_calls(self, name, {"setup": f"{what}.reset", "do_step": f"{what}.step"}, python=True)

    def expose(self, inputs: Sequence[str], outputs: Sequence[str]) -> None:
        self.buffers = Buffers(inputs, outputs)
        self._input_values = {s.name: float(s.start) for s in self.controller.inputs}
        self._input_index = [(n, i) for i, n in enumerate(inputs)]
        self.buffers.outputs[:] = [self.outputs[n].start for n in outputs]

    def setup(self, start_time: float, stop_time: float | None) -> None:
        self.controller.reset()

    def set_inputs(self, values: np.ndarray) -> None:
        buffer = self.buffers.inputs
        if values is not buffer:
            buffer[:] = values
        for name, i in self._input_index:
            self._input_values[name] = float(buffer[i])

    def get_outputs(self) -> np.ndarray:
        return self.buffers.outputs

    def start(self) -> None:
        pass

    def do_step(self, t: float, h: float) -> None:
        what = f"participant '{self.name}' ({self.registered_name or type(self.controller).__name__})"
        try:
            result = self.controller.step(t, self._input_values)
        except Exception as exc:
            raise ControllerError(f"{what} failed at t = {t:g} s: {type(exc).__name__}: {exc}",
                                  self.name, t) from exc
        if not isinstance(result, Mapping):
            raise ControllerError(f"{what} returned {type(result).__name__} at t = {t:g} s, "
                                  f"not a mapping of output names to values", self.name, t)
        out = self.buffers.outputs
        try:
            for i, name in enumerate(self.buffers.output_names):
                out[i] = result[name]
        except KeyError as exc:
            raise ControllerError(f"{what} returned no value for output {exc} at t = {t:g} s", self.name, t) from None
        except (TypeError, ValueError) as exc:
            raise ControllerError(f"{what} returned a value that is not a number at t = {t:g} s: {exc}",
                                  self.name, t) from None

    def terminate(self) -> None:
        pass
