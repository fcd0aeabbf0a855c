"""The participant protocol: everything that takes part in a run.

A participant is an FMU, a Python controller or a signal source. The master algorithm sees only
this protocol, in this call order (after libcosim's ``slave``):

1. ``inputs`` and ``outputs`` are available from construction: name -> :class:`Variable`, with
   causality, type and unit. The two are separate namespaces: a controller may publish an
   output with the name of an input it echoes (``mpc.v_ref``).
2. ``expose(inputs, outputs)`` fixes which inputs the algorithm will set and which outputs it
   will read; the participant allocates its exchange buffers for exactly these.
3. ``setup(start_time, stop_time)`` instantiates, applies parameters and start values and enters
   initialisation mode.
4. ``set_inputs(values)`` / ``get_outputs()`` exchange values, in initialisation mode and between
   steps, through the participant's :class:`Buffers`: Real values in float64 arrays, every other
   type (integers of any width, booleans, strings, binaries, enumerations) as exact Python
   values in lists, each in ``expose`` order.
5. ``start()`` leaves initialisation mode.
6. ``do_step(t, h)`` advances from communication point ``t`` by ``h`` seconds.
7. ``terminate()`` ends the run and frees resources; it is safe to call after a failure and
   more than once.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Literal, Protocol, runtime_checkable

import numpy as np

Causality = Literal["input", "output", "parameter", "calculatedParameter", "local", "independent",
                    "structuralParameter"]
VariableType = Literal["Real", "Integer", "Boolean", "String", "Enumeration", "Binary", "Clock"]


@dataclass(frozen=True)
class Variable:
    """A variable of a participant.

    ``depends_on`` lists, for an output, the inputs it depends on directly (at the same time
    instant); ``None`` means unknown, which the algorithm treats as "depends on all inputs".
    ``unit`` is ``""`` when the participant declares none. ``type`` is the kind of value
    (``Real`` for Float64 and Float32, ``Integer`` for every integer width); ``fmi_type`` the
    exact FMI type (:mod:`cosim.master.values`), which sets the value range.
    """

    name: str
    causality: Causality
    type: VariableType = "Real"
    unit: str = ""
    description: str = ""
    start: float | int | bool | str | bytes | None = None
    variability: str = "continuous"
    depends_on: tuple[str, ...] | None = ()
    fmi_type: str = ""
    initial: str | None = None
    declared_type: str | None = None

    def __post_init__(self):
        if not self.fmi_type:  # the exact type of a variable that only gives its kind
            default = {"Real": "Float64", "Integer": "Int32"}.get(self.type, self.type)
            object.__setattr__(self, "fmi_type", default)


@runtime_checkable
class Participant(Protocol):
    """See the module docstring for the call order."""

    name: str
    inputs: dict[str, Variable]
    outputs: dict[str, Variable]

    def expose(self, inputs: Sequence[str], outputs: Sequence[str]) -> None: ...

    def setup(self, start_time: float, stop_time: float | None) -> None: ...

    def set_inputs(self, values: np.ndarray) -> None: ...

    def get_outputs(self) -> np.ndarray: ...

    def start(self) -> None: ...

    def do_step(self, t: float, h: float) -> None: ...

    def terminate(self) -> None: ...


class Buffers:
    """Exchange buffers of one participant, in ``expose`` order.

    Real values (kind ``Real``) live in the float64 arrays ``inputs`` / ``outputs``; every other
    value in the lists ``input_values`` / ``output_values`` as an exact Python value.
    ``input_slots[i]`` / ``output_slots[i]`` say where the i-th exposed name lives:
    ``("real", j)`` or ``("value", j)``. Without ``input_kinds`` / ``output_kinds`` (name ->
    kind) every variable is Real, as for controllers and sources.
    """

    def __init__(self, inputs: Sequence[str], outputs: Sequence[str],
                 input_kinds: Mapping[str, str] | None = None, output_kinds: Mapping[str, str] | None = None):
        self.input_names = list(inputs)
        self.output_names = list(outputs)
        self.input_slots = _slots(self.input_names, input_kinds or {})
        self.output_slots = _slots(self.output_names, output_kinds or {})
        self.inputs = np.zeros(sum(lane == "real" for lane, _ in self.input_slots))
        self.outputs = np.zeros(sum(lane == "real" for lane, _ in self.output_slots))
        self.input_values: list = [None] * (len(self.input_names) - len(self.inputs))
        self.output_values: list = [None] * (len(self.output_names) - len(self.outputs))

    @property
    def real_output_names(self) -> list[str]:
        """The names of ``outputs``' values, in order."""
        return [n for n, (lane, _) in zip(self.output_names, self.output_slots) if lane == "real"]

    @property
    def real_input_names(self) -> list[str]:
        """The names of ``inputs``' values, in order."""
        return [n for n, (lane, _) in zip(self.input_names, self.input_slots) if lane == "real"]

    def output_slot(self, name: str) -> tuple[str, int]:
        return self.output_slots[self.output_names.index(name)]

    def input_slot(self, name: str) -> tuple[str, int]:
        return self.input_slots[self.input_names.index(name)]


def _slots(names: Sequence[str], kinds: Mapping[str, str]) -> list[tuple[str, int]]:
    slots, real, value = [], 0, 0
    for name in names:
        if kinds.get(name, "Real") == "Real":
            slots.append(("real", real))
            real += 1
        else:
            slots.append(("value", value))
            value += 1
    return slots


def sampled_participants(system) -> set[str]:
    """The participants whose commands are recorded in the row of the time they were computed
    (docs/orchestrator.md, "Recording"): sampled controllers (``sampled_outputs``: cosim's
    controllers, and FMUs with cosim's annotation), whose command computed in the step from t_k
    is published after that step; the recorder moves their columns one row earlier. A sampled FMU
    stepped every n T_s (n > 1) publishes at t_k + n T_s (FMI's rule) and stays there, as every
    other FMU does. ``system``: anything with ``participants`` and ``decimation`` (an algorithm,
    a built system)."""
    decimation = getattr(system, "decimation", {}) or {}
    return {name for name, p in system.participants.items() if getattr(p, "sampled_outputs", False)
            and (getattr(p, "outputs_computed_in_step", False) or decimation.get(name, 1) == 1)}
