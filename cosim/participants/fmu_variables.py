"""An FMU's variables as its model description declares them, and as cosim exchanges them.

The model description declares :class:`ModelVariable` s: a scalar, or an FMI 3.0 array whose
extents are fixed or given by structural parameters. cosim exchanges *elements*: a scalar is one
element named like the variable, an array of shape (2, 3) named ``A`` has the elements ``A[1,1]``,
``A[1,2]``, ... ``A[2,3]`` (1-based, row-major: the order of the values in FMI 3.0's get and set
calls). :class:`Layout` computes the elements for given structural parameter values, so that
buffers are always sized from the model description and the values the run sets.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from cosim.master.participant import Variable
from cosim.master.values import FMI_TYPES, exact_value, value_problem


@dataclass(frozen=True)
class ModelVariable:
    """One variable of modelDescription.xml (an array is one ModelVariable).

    ``dimensions`` holds, per dimension, its fixed extent (int) or the name of the structural
    parameter that gives it (str). ``depends_on`` lists, for an output, the inputs it depends on
    directly (None: unknown, that is all of them). ``start`` is the model description's start
    value as Python value(s): a list for an array.
    """

    name: str
    vr: int
    fmi_type: str
    causality: str
    variability: str
    initial: str | None
    unit: str = ""
    description: str = ""
    start: Any = None
    dimensions: tuple[int | str, ...] = ()
    declared_type: str | None = None
    depends_on: tuple[str, ...] | None = ()
    sourceline: int | None = None
    min: float | int | None = None  # the model description's bounds (its own or its declared type's)
    max: float | int | None = None

    def bound_problem(self, value: Any) -> str | None:
        """Why a numeric ``value`` is outside what the variable accepts: NaN for a float, or past
        ``min`` / ``max``; None when it is inside (or not a number)."""
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return None
        if isinstance(value, float) and value != value:
            return f"'{self.name}' cannot be NaN"
        if self.min is not None and value < self.min:
            return f"'{self.name}' = {value!r} is below its minimum {self.min!r} (modelDescription.xml)"
        if self.max is not None and value > self.max:
            return f"'{self.name}' = {value!r} is above its maximum {self.max!r} (modelDescription.xml)"
        return None

    @property
    def kind(self) -> str:
        return FMI_TYPES[self.fmi_type].kind

    @property
    def is_array(self) -> bool:
        return bool(self.dimensions)


def element_names(name: str, shape: tuple[int, ...]) -> list[str]:
    """``y`` (3,) -> ``y[1], y[2], y[3]``; ``A`` (2, 2) -> ``A[1,1], A[1,2], A[2,1], A[2,2]``."""
    if not shape:
        return [name]
    return [f"{name}[{','.join(str(i + 1) for i in index)}]"
            for index in itertools.product(*(range(n) for n in shape))]


def flat_values(value: Any) -> list:
    """A (possibly nested) list of values, flattened row-major."""
    if isinstance(value, (list, tuple)):
        return [x for item in value for x in flat_values(item)]
    return [value]


@dataclass
class Layout:
    """The elements of an FMU's variables for given structural parameter values.

    ``variables``: element name -> :class:`Variable` (what connections, recording and the
    participant protocol see); ``element_of``: element name -> (model variable name, flat index);
    ``arrays``: array name -> its element names; ``shapes``: model variable name -> shape.
    """

    model_variables: Mapping[str, ModelVariable]
    structural: Mapping[str, int] = field(default_factory=dict)
    variables: dict[str, Variable] = field(init=False)
    element_of: dict[str, tuple[str, int]] = field(init=False)
    arrays: dict[str, list[str]] = field(init=False)
    shapes: dict[str, tuple[int, ...]] = field(init=False)

    def __post_init__(self):
        self.shapes = {name: self.shape_of(mv) for name, mv in self.model_variables.items()}
        self.variables, self.element_of, self.arrays = {}, {}, {}
        for name, mv in self.model_variables.items():
            elements = element_names(name, self.shapes[name])
            if mv.is_array:
                self.arrays[name] = elements
            starts = self._starts(mv, len(elements))
            depends = self._element_depends(mv)
            for index, element in enumerate(elements):
                self.element_of[element] = (name, index)
                self.variables[element] = Variable(
                    name=element, causality=mv.causality, type=mv.kind, unit=mv.unit,
                    description=mv.description, start=starts[index], variability=mv.variability,
                    depends_on=depends, fmi_type=mv.fmi_type, initial=mv.initial,
                    declared_type=mv.declared_type)

    def shape_of(self, mv: ModelVariable) -> tuple[int, ...]:
        shape = []
        for extent in mv.dimensions:
            if isinstance(extent, str):
                value = self.structural.get(extent)
                if value is None:
                    start = self.model_variables[extent].start
                    value = int(start) if start is not None else 0
                extent = int(value)
            shape.append(extent)
        return tuple(shape)

    def size_of(self, name: str) -> int:
        return math.prod(self.shapes[name])

    def _starts(self, mv: ModelVariable, n: int) -> list:
        if mv.start is None:
            return [None] * n
        values = flat_values(mv.start)
        if len(values) == 1 and n != 1:
            values = values * n  # one start value for every element
        return (values + [None] * n)[:n]

    def _element_depends(self, mv: ModelVariable) -> tuple[str, ...] | None:
        if mv.causality != "output":
            return ()
        if mv.depends_on is None:
            return None
        return tuple(e for name in mv.depends_on if name in self.model_variables
                     for e in element_names(name, self.shapes[name]))


def enumeration_problem(mv: ModelVariable, enumerations: Mapping[str, Mapping[str, int]],
                        value: Any) -> str | None:
    """Why ``value`` (item names already replaced by their values) is not an item of the
    enumeration of ``mv`` (``enumerations``: the FMU's, type name -> item name -> value): an
    unknown name, or a number that is no item's value; None when every value is an item (or
    ``mv`` is no Enumeration with items)."""
    items = enumerations.get(mv.declared_type or "", {}) if mv.fmi_type == "Enumeration" else {}
    if not items:
        return None
    for v in flat_values(value):
        if isinstance(v, bool) or v in items.values():
            continue
        if isinstance(v, (str, int)):
            return not_an_item(f"'{mv.name}' = {v!r}", mv.declared_type, items)
    return None


def not_an_item(what: str, enumeration: str, items: Mapping[str, int]) -> str:
    """``"<what> is not an item of <enumeration> (its items: Off = 1, ...)"``."""
    listed = ", ".join(f"{name} = {number}" for name, number in items.items())
    return f"{what} is not an item of {enumeration} (its items: {listed})"


def array_value_problem(mv: ModelVariable, shape: tuple[int, ...], value: Any, fmi_version: int) -> str | None:
    """Why ``value`` cannot be the value of the array ``mv`` of ``shape`` (None when it can): a
    list of ``prod(shape)`` values (flat, or nested row-major), or one value for every element."""
    values = flat_values(value)
    n = math.prod(shape)
    if len(values) not in (1, n):
        return (f"'{mv.name}' has {n} elements (shape {'x'.join(map(str, shape)) or 'scalar'}); expected "
                f"{n} values, got {len(values)}")
    for v in values:
        problem = value_problem(mv.fmi_type, v, fmi_version)
        if problem:
            return f"'{mv.name}' is {mv.fmi_type}; {problem}"
    return None


def array_values(mv: ModelVariable, shape: tuple[int, ...], value: Any) -> list:
    """The flat list of exact values of ``value`` (checked by :func:`array_value_problem`)."""
    values = [exact_value(mv.fmi_type, v) for v in flat_values(value)]
    n = math.prod(shape)
    return values * n if len(values) == 1 and n != 1 else values
