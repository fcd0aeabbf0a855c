"""Typed value exchange with one FMU instance: one C call per FMI type and direction per step.

The exposed inputs and outputs of an FMU (elements: ``y[2]`` is element 2 of the array ``y``)
are grouped by FMI type. Each :class:`Group` holds the value references of its model variables
and a C buffer sized from the model description (an array contributes all its elements, even
when only some are exposed), so a get or set never passes a count smaller than the variables'
sizes. After every get the group checks a guard zone of :data:`GUARD` elements behind its buffer:
an FMU that writes more values than it was given stops the run with a
:class:`~cosim.errors.ValueRangeError` instead of corrupting memory.

The common case, scalar Float64 outputs only (every plant of this project), keeps today's fast
path: the participant's float64 exchange array *is* the C buffer and a step costs one call.
Values of the other types reach the lanes of :class:`~cosim.master.participant.Buffers` as exact
Python values; integers are range-checked before they are set (ctypes would wrap them).
"""

from __future__ import annotations

import ctypes
from collections.abc import Callable, Sequence

from cosim.errors import ValueRangeError
from cosim.master.participant import Buffers
from cosim.master.values import FMI_TYPES, enumeration_range
from cosim.participants.fmi_rules import c_type
from cosim.participants.fmu_variables import Layout, ModelVariable

GUARD = 8  # elements of guard zone behind every typed buffer
_GUARD_BYTE = 0xA5

# The function name of each FMI type's getter / setter per FMI version ("Get" / "Set" is inserted).
_FMI12_NAMES = {"Float64": "Real", "Int32": "Integer", "Enumeration": "Integer", "Boolean": "Boolean",
                "String": "String"}


def function_name(fmi_version: int, fmi_type: str, verb: str) -> str:
    """``fmi2GetReal``, ``fmi3SetInt64``, ... for an FMI type (Enumeration: the integer functions)."""
    if fmi_version < 3:
        return f"fmi{fmi_version}{verb}{_FMI12_NAMES[fmi_type]}"
    return f"fmi3{verb}{'Int64' if fmi_type == 'Enumeration' else fmi_type}"


class Group:
    """The exposed model variables of one FMI type in one direction, exchanged in one C call."""

    def __init__(self, fmi_type: str, variables: Sequence[ModelVariable], sizes: Sequence[int], fmi_version: int):
        self.fmi_type = fmi_type
        self.kind = FMI_TYPES[fmi_type].kind
        self.fmi_version = fmi_version
        self.names = [v.name for v in variables]
        self.n_vr = len(variables)
        self.n = sum(sizes)
        self.vrs = (ctypes.c_uint * self.n_vr)(*[v.vr for v in variables])
        self.offsets = {}
        offset = 0
        for v, size in zip(variables, sizes):
            self.offsets[v.name] = offset
            offset += size
        if self.kind == "String":
            self.values = (ctypes.c_char_p * max(self.n, 1))()
        elif self.kind == "Binary":
            self.values = (ctypes.POINTER(ctypes.c_ubyte) * max(self.n, 1))()
            self.sizes = (ctypes.c_size_t * max(self.n, 1))()
        else:
            self.ctype = c_type(fmi_type, fmi_version)
            self.values = (self.ctype * (self.n + GUARD))()
            self._guard_at = ctypes.addressof(self.values) + self.n * ctypes.sizeof(self.ctype)
            self._guard_len = GUARD * ctypes.sizeof(self.ctype)
            ctypes.memset(self._guard_at, _GUARD_BYTE, self._guard_len)
        self._keep: list = []  # the bytes that set strings / binaries point into
        self.low, self.high = self._range()

    def _range(self) -> tuple[int | None, int | None]:
        t = FMI_TYPES[self.fmi_type]
        if t.kind == "Enumeration" or (self.fmi_version < 3 and t.kind == "Integer"):
            return enumeration_range(self.fmi_version)
        return t.low, t.high

    def guard_intact(self) -> bool:
        if self.kind in ("String", "Binary"):
            return True
        return ctypes.string_at(self._guard_at, self._guard_len) == bytes([_GUARD_BYTE]) * self._guard_len

    def read(self, index: int):
        """Element ``index`` of the buffer as an exact Python value."""
        if self.kind == "String":
            raw = self.values[index]
            return "" if raw is None else raw.decode("utf-8", "replace")
        if self.kind == "Binary":
            pointer, size = self.values[index], self.sizes[index]
            return b"" if not pointer or not size else ctypes.string_at(ctypes.cast(pointer, ctypes.c_void_p), size)
        value = self.values[index]
        if self.kind in ("Boolean", "Clock"):
            return value not in (0, False, b"\x00")
        return value

    def write(self, index: int, value) -> str | None:
        """Store ``value`` as element ``index``; the reason when it does not fit the type."""
        if self.kind == "String":
            data = str(value).encode("utf-8")
            self._keep.append(data)
            self.values[index] = data
            return None
        if self.kind == "Binary":
            data = bytes(value)
            buffer = (ctypes.c_ubyte * max(len(data), 1)).from_buffer_copy(data or b"\0")
            self._keep.append(buffer)
            self.values[index] = ctypes.cast(buffer, ctypes.POINTER(ctypes.c_ubyte))
            self.sizes[index] = len(data)
            return None
        if self.kind in ("Boolean", "Clock"):
            self.values[index] = (b"\x01" if value else b"\x00") if self.fmi_version == 1 else bool(value)
            return None
        if self.kind == "Real":
            self.values[index] = float(value)
            return None
        if isinstance(value, bool) or not isinstance(value, int):
            if isinstance(value, float) and value.is_integer():
                value = int(value)
            else:
                return f"{value!r} is not an integer ({self.fmi_type})"
        if not self.low <= value <= self.high:
            return f"{value} is out of the range of {self.fmi_type} ({self.low} .. {self.high})"
        self.values[index] = value
        return None

    def clear_kept(self) -> None:
        self._keep.clear()


class Exchange:
    """The per-step exchange of one FMU instance (see the module docstring).

    ``buffers`` holds the exposed elements; ``layout`` maps them to model variables; ``starts``
    gives the value of every input element that is not exposed but belongs to an exposed array.
    """

    def __init__(self, name: str, layout: Layout, buffers: Buffers, fmi_version: int,
                 starts: dict[str, object]):
        self.name = name
        self.layout = layout
        self.buffers = buffers
        self.fmi_version = fmi_version
        self.out_groups, self.out_map = self._plan(buffers.output_names, buffers.output_slots)
        self.in_groups, self.in_map = self._plan(buffers.input_names, buffers.input_slots)
        self.fast_out = self._fast(buffers.output_names, self.out_groups, len(buffers.outputs))
        self.fast_in = self._fast(buffers.input_names, self.in_groups, len(buffers.inputs))
        self._fill_input_starts(starts)

    # -- plan -----------------------------------------------------------------------------------

    def _plan(self, names: Sequence[str], slots):
        """Groups by FMI type, and per exposed element: (group, buffer index, lane, lane index)."""
        by_type: dict[str, list[str]] = {}
        for element in names:
            base, _ = self.layout.element_of[element]
            mv = self.layout.model_variables[base]
            members = by_type.setdefault(mv.fmi_type, [])
            if base not in members:
                members.append(base)
        groups = {}
        for fmi_type, bases in by_type.items():
            mvs = [self.layout.model_variables[b] for b in bases]
            groups[fmi_type] = Group(fmi_type, mvs, [self.layout.size_of(b) for b in bases], self.fmi_version)
        mapping = []
        for element, (lane, index) in zip(names, slots):
            base, flat = self.layout.element_of[element]
            group = groups[self.layout.model_variables[base].fmi_type]
            mapping.append((group, group.offsets[base] + flat, lane, index, element))
        return list(groups.values()), mapping

    def _fast(self, names, groups, n_real) -> bool:
        """Scalar Float64 only, in lane order: the lane array can be the C buffer itself."""
        if len(groups) != 1 or groups[0].fmi_type != "Float64" or groups[0].n != len(names) or n_real != len(names):
            return False
        return all(self.layout.element_of[e][1] == 0 and not self.layout.model_variables[
            self.layout.element_of[e][0]].is_array for e in names)

    def _fill_input_starts(self, starts: dict[str, object]) -> None:
        for group in self.in_groups:
            for base in group.names:
                for flat, element in enumerate(self.layout.arrays.get(base, [base])):
                    value = starts.get(element, self.layout.variables[element].start)
                    if value is not None:
                        group.write(group.offsets[base] + flat, value)

    # -- per step -------------------------------------------------------------------------------

    def bind(self, functions: dict, component, real_in_ptr, real_out_ptr) -> None:
        """Bind the raw C functions; the fast paths pass the lane arrays themselves."""
        def call(group: Group, verb: str, pointer=None) -> tuple[Callable, tuple]:
            fn = functions[function_name(self.fmi_version, group.fmi_type, verb)]
            values = pointer if pointer is not None else group.values
            if self.fmi_version < 3:
                return fn, (component, group.vrs, group.n_vr, values)
            if group.kind == "Binary":
                return fn, (component, group.vrs, group.n_vr, group.sizes, values, group.n)
            return fn, (component, group.vrs, group.n_vr, values, group.n)

        self._get_calls = [(g, *call(g, "Get", real_out_ptr if self.fast_out else None)) for g in self.out_groups]
        self._set_calls = [(g, *call(g, "Set", real_in_ptr if self.fast_in else None)) for g in self.in_groups]

    def overrun_error(self, position: int) -> ValueRangeError:
        """The error for a getter (the ``position``-th output group) that wrote past its buffer."""
        group, fn, _ = self._get_calls[position]
        return ValueRangeError(self.name, ", ".join(group.names), None,
                               f"{fn.__name__} wrote past the {group.n} values it was given: the FMU is "
                               f"broken (memory past the buffer was overwritten; the run stops)")

    def get(self, raise_status) -> None:
        """Read every exposed output into the lanes; ``raise_status(function, status)`` on error."""
        for position, (group, fn, args) in enumerate(self._get_calls):
            status = fn(*args)
            if status > 1:
                raise_status(fn.__name__, status)
            if not self.fast_out and not group.guard_intact():
                raise self.overrun_error(position)
        if self.fast_out:
            return
        real, values = self.buffers.outputs, self.buffers.output_values
        for group, index, lane, lane_index, _ in self.out_map:
            value = group.read(index)
            if lane == "real":
                real[lane_index] = value
            else:
                values[lane_index] = value

    def read_values(self) -> None:
        """Read the value lane (outputs that are not Real) from the getters' buffers, without a call."""
        values = self.buffers.output_values
        for group, index, lane, lane_index, _ in self.out_map:
            if lane == "value":
                values[lane_index] = group.read(index)

    def call_name(self, verb: str, position: int) -> str:
        """The FMI function of the ``position``-th ``Get`` or ``Set`` call (``fmi2GetReal``, ...)."""
        return (self._get_calls if verb == "Get" else self._set_calls)[position][1].__name__

    def compiled_calls(self, functions: dict):
        """What the compiled loop needs to make this exchange's calls: ``(set calls, get calls,
        in_map, out_map, value_slots)`` (:class:`cosim.master.compiled.CompiledUnit`), or None
        when a group has no C buffer the loop handles (String, Binary, Clock) or an input is not Real."""
        from cosim.master.compiled import GroupCall, c_type_code

        def calls(groups: list[Group], verb: str, fast: bool, lane) -> list[GroupCall] | None:
            result = []
            for group in groups:
                code = c_type_code(group.fmi_type, self.fmi_version)
                if code is None:
                    return None
                fn = functions[function_name(self.fmi_version, group.fmi_type, verb)]
                address = lane.ctypes.data if fast else ctypes.addressof(group.values)
                result.append(GroupCall(ctypes.cast(fn, ctypes.c_void_p).value, group.vrs, group.n_vr, address,
                                        group.n, code, ctypes.sizeof(group.ctype),
                                        0 if fast else group._guard_len, _GUARD_BYTE))
            return result

        set_calls = calls(self.in_groups, "Set", self.fast_in, self.buffers.inputs)
        get_calls = calls(self.out_groups, "Get", self.fast_out, self.buffers.outputs)
        if set_calls is None or get_calls is None:
            return None
        position_in = {id(g): i for i, g in enumerate(self.in_groups)}
        position_out = {id(g): i for i, g in enumerate(self.out_groups)}
        in_map, out_map, value_slots = [], [], {}
        for group, index, lane, lane_index, _ in self.in_map:
            if lane != "real":
                return None
            if not self.fast_in:
                in_map.append((position_in[id(group)], index, lane_index))
        for group, index, lane, lane_index, _ in self.out_map:
            if lane == "value":
                value_slots[lane_index] = (position_out[id(group)], index)
            elif not self.fast_out:
                out_map.append((position_out[id(group)], index, lane_index))
        return set_calls, get_calls, in_map, out_map, value_slots

    def set(self, raise_status, time: float | None = None) -> None:
        """Write every exposed input from the lanes into the FMU."""
        if not self.fast_in:
            real, values = self.buffers.inputs, self.buffers.input_values
            for group in self.in_groups:
                group.clear_kept()
            for group, index, lane, lane_index, element in self.in_map:
                value = real[lane_index] if lane == "real" else values[lane_index]
                if value is None:
                    continue  # not driven yet: the FMU keeps its own value
                problem = group.write(index, value)
                if problem:
                    raise ValueRangeError(self.name, element, value, problem, time)
        for group, fn, args in self._set_calls:
            status = fn(*args)
            if status > 1:
                raise_status(fn.__name__, status)
