"""A fake participant for algorithm tests: behaviour given as plain functions (no FMU).

``FakeParticipant(name, inputs, outputs, step=..., evaluate=...)``:
* ``step(t, h, inputs, state) -> state`` advances the internal state (default: keep it);
* ``evaluate(inputs, state) -> outputs`` gives the outputs (a dict), called after every step
  and whenever outputs are read in initialisation;
* ``feedthrough``: names of outputs that depend directly on all inputs.
Every call is logged in ``calls`` as (method, t, h) so tests can assert the call sequence.
"""

from __future__ import annotations

import numpy as np

from cosim.master.participant import Buffers, Variable


class FakeParticipant:
    def __init__(self, name, inputs=(), outputs=(), step=None, evaluate=None, state=None,
                 feedthrough=(), units=None):
        units = units or {}
        self.name = name
        self.inputs = {n: Variable(n, "input", "Real", units.get(n, "")) for n in inputs}
        self.outputs = {n: Variable(n, "output", "Real", units.get(n, ""),
                                    depends_on=tuple(inputs) if n in feedthrough else ())
                        for n in outputs}
        self._step = step or (lambda t, h, u, x: x)
        self._evaluate = evaluate or (lambda u, x: {})
        self.state = state
        self.calls: list[tuple] = []
        self.buffers = Buffers([], [])

    def expose(self, inputs, outputs):
        self.buffers = Buffers(inputs, outputs)

    def _input_dict(self):
        values = {n: 0.0 for n in self.inputs}
        values.update(zip(self.buffers.input_names, self.buffers.inputs))
        return values

    def setup(self, start_time, stop_time):
        self.calls.append(("setup", start_time, stop_time))

    def set_inputs(self, values):
        if values is not self.buffers.inputs:
            self.buffers.inputs[:] = values

    def get_outputs(self):
        result = self._evaluate(self._input_dict(), self.state)
        for i, n in enumerate(self.buffers.output_names):
            self.buffers.outputs[i] = result.get(n, 0.0)
        return self.buffers.outputs

    def start(self):
        self.calls.append(("start",))

    def do_step(self, t, h):
        self.calls.append(("do_step", t, h))
        self.state = self._step(t, h, self._input_dict(), self.state)

    def terminate(self):
        self.calls.append(("terminate",))


def integrator(name="plant", gain=1.0):
    """x' = gain * u, output y = x (no feedthrough), explicit Euler over each step (exact for constant u)."""
    return FakeParticipant(name, ["u"], ["y"], step=lambda t, h, u, x: x + gain * h * u["u"],
                           evaluate=lambda u, x: {"y": x}, state=0.0)


class SampledGain:
    """A controller whose output, computed in do_step, is k * (r - y) and then held (feedthrough)."""

    def __new__(cls, name="ctrl", k=0.5, r=1.0):
        holder = {"u": 0.0}

        def step(t, h, u, x):
            holder["u"] = k * (r - u["y"])
            return x

        return FakeParticipant(name, ["y"], ["u"], step=step, evaluate=lambda u, x: {"u": holder["u"]},
                               feedthrough=("u",))


def as_array(values):
    return np.asarray(values, dtype=float)
