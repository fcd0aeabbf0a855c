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
   steps. Values are float64 arrays ordered as in ``expose``; integers and booleans travel as
   exact floats.
5. ``start()`` leaves initialisation mode.
6. ``do_step(t, h)`` advances from communication point ``t`` by ``h`` seconds.
7. ``terminate()`` ends the run and frees resources; it is safe to call after a failure and
   more than once.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal, Protocol, runtime_checkable

import numpy as np

Causality = Literal["input", "output", "parameter", "calculatedParameter", "local", "independent",
                    "structuralParameter"]
VariableType = Literal["Real", "Integer", "Boolean", "String", "Enumeration"]


@dataclass(frozen=True)
class Variable:
    """A variable of a participant.

    ``depends_on`` lists, for an output, the inputs it depends on directly (at the same time
    instant); ``None`` means unknown, which the algorithm treats as "depends on all inputs".
    ``unit`` is ``""`` when the participant declares none.
    """

    name: str
    causality: Causality
    type: VariableType = "Real"
    unit: str = ""
    description: str = ""
    start: float | int | bool | str | None = None
    variability: str = "continuous"
    depends_on: tuple[str, ...] | None = ()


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
    """Exchange buffers of one participant: input and output values in ``expose`` order."""

    def __init__(self, inputs: Sequence[str], outputs: Sequence[str]):
        self.input_names = list(inputs)
        self.output_names = list(outputs)
        self.inputs = np.zeros(len(self.input_names))
        self.outputs = np.zeros(len(self.output_names))
