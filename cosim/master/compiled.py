"""The compiled stepping loop: the macro steps of FMU participants run in C.

``fmus/loop/cosim_loop.c`` (built by ``cosim build-fmus`` into ``fmus/build/loop/<platform>/``)
steps FMI 2.0 / 3.0 Co-Simulation FMUs through the FMI functions fmpy loaded, with the arithmetic
of :class:`~cosim.master.algorithm.FixedStepAlgorithm` (same order, same roundings), and records
rows straight into the recorder's chunk buffer. Python enters it once per chunk, and once per
step of a Python participant (a controller, a source, a Model Exchange FMU), which Python takes
before the loop goes on: the FMU-only steps between two samples of a 0.1 s controller over a
0.01 s plant run in C, and so do the FMU steps around each sample. Results
are bit-identical to the Python loop (tested on every example scenario).

Everything Python must decide or report returns to Python, which acts as the Python loop would
and resumes the loop where it stopped: an FMI error status, a discarded step or a request to
terminate, a NaN or inf input or output (an error, or a warning under ``nan_policy: warn``), a
getter that wrote past its buffer.

What the loop takes: every participant that offers :meth:`compiled_unit`: FMI 2.0 / 3.0
Co-Simulation FMUs whose exposed variables are numbers of any FMI type, and signal sources whose
exposed signals are Real profiles (constant, step, piecewise linear, CSV), evaluated in C as
:class:`~cosim.participants.sources.Profile` evaluates them; every other participant is a Python
participant. Which engine ran, and why, is in :attr:`CompiledLoop.engine` and in
run.json (``loop``). The Python loop runs instead when:

* the library is not built (``cosim build-fmus``) or ``COSIM_LOOP=python``;
* a connection is not Real to Real (``convert:``, value maps, integer or Boolean connections);
* a block of participants is iterated (``loops: iterate``);
* an observer other than one recorder watches, or a recorded value column is not an FMU's;
* an FMU steps every n > 1 steps and exposes outputs that are not Real;
* the run is longer than 2^53 ns (104 days: time in ticks would no longer be exact in a double).

``COSIM_LOOP=compiled`` makes any of these an error instead (:class:`CompiledLoopUnavailable`).
"""

from __future__ import annotations

import ctypes
import os
import platform
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cosim.errors import CosimError, TerminationRequested
from cosim.master import shield
from cosim.master.shield import shielded

ABI_VERSION = 4
ENV = "COSIM_LOOP"  # auto (default) | python | compiled
LIBRARY_ENV = "COSIM_LOOP_LIBRARY"  # a path to the library, instead of the build folder's

# The C type codes of the loop's buffers (cosim_loop.c: CL_F64 ...).
C_TYPES = {"Float64": 0, "Float32": 1, "Int8": 2, "UInt8": 3, "Int16": 4, "UInt16": 5, "Int32": 6,
           "UInt32": 7, "Int64": 8, "UInt64": 9}
BOOL8, BOOL32 = 10, 11

DONE, CHUNK_FULL, PYTHON_UNIT, ERROR, NONFINITE_INPUT, NONFINITE_OUTPUT, DISCARD, TERMINATE, \
    STEP_UNRECORDED, OVERRUN, STOP = range(11)
CALL_NONE, CALL_SET, CALL_DO_STEP, CALL_GET = range(4)


class CompiledLoopUnavailable(CosimError):
    """``COSIM_LOOP=compiled`` was asked for, but this run cannot use the compiled loop."""


def c_type_code(fmi_type: str, fmi_version: int) -> int | None:
    """The loop's code for the buffer of an FMI type's getter / setter, None if it has none
    (String, Binary, Clock). FMI 2.0 Booleans are ints; Enumerations are Int32 before FMI 3.0."""
    if fmi_type == "Boolean":
        return BOOL32 if fmi_version == 2 else BOOL8
    if fmi_type == "Enumeration":
        return C_TYPES["Int32"] if fmi_version < 3 else C_TYPES["Int64"]
    return C_TYPES.get(fmi_type)


# -- what a participant hands to the loop --------------------------------------------------------

@dataclass
class GroupCall:
    """One getter or setter call of a unit: ``function(component, vrs, n_vr, values[, n])``."""

    function: int            # the address of the FMI function
    vrs: object              # ctypes array of value references
    n_vr: int
    values: int              # the address of the buffer (n elements, then the guard zone)
    n: int
    ctype: int
    itemsize: int
    guard_bytes: int = 0
    guard_byte: int = 0


@dataclass
class CompiledUnit:
    """What an FMU participant gives the compiled loop (:meth:`compiled_unit`).

    ``in_map`` / ``out_map``: ``(group, buffer index, real lane index)`` for every real lane
    element whose buffer is not the lane itself. ``value_slots``: value lane index -> ``(get group,
    buffer index)``. The callbacks raise what the Python loop would raise at that point:
    ``fail(call, group, status, time)``, ``discarded(time)`` (fmi2DoStep returned Discard),
    ``terminated()`` (fmi3DoStep set terminateSimulation), ``overrun(group)``.
    ``refresh_values()`` reads the value lane from the get buffers (after C steps); ``mark()`` is
    called before every entry into C (what ``discarded`` compares with: the FMU's error count).
    ``labels``: the call names the run guard reports, per call code.
    """

    fmi_version: int
    component: int
    do_step: int
    step_flags: tuple[int, int, int, int]
    set_groups: list[GroupCall]
    get_groups: list[GroupCall]
    in_map: list[tuple[int, int, int]]
    out_map: list[tuple[int, int, int]]
    value_slots: dict[int, tuple[int, int]]
    fail: Callable[[int, int, int, float], None]
    discarded: Callable[[float], None]
    terminated: Callable[[], None]
    overrun: Callable[[int], None]
    refresh_values: Callable[[], None] | None
    mark: Callable[[], None] | None = None  # called before every entry into C
    labels: dict[int, str] = field(default_factory=dict)


@dataclass
class CompiledSource:
    """What a signal source gives the compiled loop: its Real profiles as ``(times, values,
    step, index of its Real outputs)`` (float64 arrays, kept alive by the source); the loop
    evaluates them as :class:`cosim.participants.sources.Profile` does."""

    profiles: list[tuple[np.ndarray, np.ndarray, bool, int]]


# -- the C layout (cosim_loop.c), mirrored ---------------------------------------------------------

_i32, _i64, _p, _d = ctypes.c_int32, ctypes.c_int64, ctypes.c_void_p, ctypes.c_double


class _Group(ctypes.Structure):
    _fields_ = [("function", _p), ("vrs", _p), ("n_vr", ctypes.c_size_t), ("values", _p), ("n", ctypes.c_size_t),
                ("ctype", _i32), ("guard_bytes", _i32), ("guard_byte", ctypes.c_uint8), ("pad", ctypes.c_uint8 * 7)]


class _Map(ctypes.Structure):
    _fields_ = [("group", _i32), ("index", _i32), ("lane_index", _i32), ("pad", _i32)]


class _Transfer(ctypes.Structure):
    _fields_ = [("source", _p), ("target", _p), ("scale", _d), ("offset", _d)]


class _Profile(ctypes.Structure):
    _fields_ = [("times", _p), ("values", _p), ("n", _i64), ("step", _i32), ("lane_index", _i32)]


class _Unit(ctypes.Structure):
    _fields_ = [("python", _i32), ("fmi_version", _i32), ("factor", _i64), ("check_inputs", _i32),
                ("check_outputs", _i32), ("component", _p), ("do_step", _p), ("event_needed", _p),
                ("terminate", _p), ("early_return", _p), ("last_time", _p), ("n_set", _i32), ("n_get", _i32),
                ("n_in_map", _i32), ("n_out_map", _i32), ("set", _p), ("get", _p), ("in_map", _p),
                ("out_map", _p), ("inputs", _p), ("outputs", _p), ("n_inputs", _i32), ("n_outputs", _i32),
                ("published", _p), ("n_after", _i32), ("pad", _i32), ("after", _p), ("labels", ctypes.c_char_p * 4),
                ("n_profiles", _i32), ("pad2", _i32), ("profiles", _p)]


class _Loop(ctypes.Structure):
    _fields_ = [("abi_version", _i32), ("n_units", _i32), ("units", _p), ("n_snapshot", _i32), ("pad0", _i32),
                ("snapshot", _p), ("start_ticks", _i64), ("step_ticks", _i64), ("k", _i64), ("k_end", _i64),
                ("n_real", _i32), ("n_value", _i32), ("real_sources", _p), ("value_sources", _p),
                ("value_ctypes", _p), ("real_chunk", _p), ("value_chunk", _p), ("fill", _i64),
                ("chunk_rows", _i64), ("pos", _i32), ("stage", _i32), ("terminated", _i32), ("unit", _i32),
                ("call", _i32), ("group", _i32), ("status", _i32), ("current_unit", _i32),
                ("current_call", _i32), ("progress", _p), ("stop", _p)]


_STRUCTS = (_Group, _Map, _Transfer, _Unit, _Loop, _Profile)


# -- the library ---------------------------------------------------------------------------------

def _platform_name() -> str:
    machine = platform.machine().lower()
    arch = "aarch64" if machine in ("aarch64", "arm64") else "x86_64" if machine in ("x86_64", "amd64") else machine
    system = "windows" if sys.platform.startswith("win") else "darwin" if sys.platform == "darwin" else "linux"
    return f"{arch}-{system}"


def library_path() -> Path:
    """Where the native library is looked for: ``$COSIM_LOOP_LIBRARY``, else ``loop/<platform>/``
    of the build folder (``fmus/build/`` of a checkout, the user cache when installed), else of the
    prebuilt folder a release wheel ships (:mod:`cosim.resources`)."""
    from cosim import resources

    if os.environ.get(LIBRARY_ENV):
        return Path(os.environ[LIBRARY_ENV])
    name = _platform_name()
    file = ("cosim_loop.dll" if name.endswith("windows") else
            "libcosim_loop.dylib" if name.endswith("darwin") else "libcosim_loop.so")
    built = resources.build_dir() / "loop" / name / file
    prebuilt = resources.prebuilt_dir() / "loop" / name / file
    return built if built.is_file() or not prebuilt.is_file() else prebuilt


_library: tuple[object, str] | None = None

# The file descriptor that Python's faulthandler writes to (set by cosim.runtime.isolate's
# enable_fault_dump): the loop writes the call it was making there before a crash dump.
crash_fd: int | None = None


def load_library():
    """``(library, "")`` or ``(None, why it cannot be used)``; loaded once per process."""
    global _library
    if _library is not None:
        return _library
    path = library_path()
    if not path.is_file():
        _library = (None, f"{path} is not built (cosim build-fmus builds it)")
        return _library
    try:
        lib = ctypes.CDLL(str(path))
    except OSError as exc:
        _library = (None, f"{path} cannot be loaded: {exc}")
        return _library
    lib.cosim_loop_abi_version.restype = ctypes.c_int
    lib.cosim_loop_sizeof.restype = ctypes.c_size_t
    lib.cosim_loop_sizeof.argtypes = [ctypes.c_int]
    lib.cosim_loop_run.restype = ctypes.c_int
    lib.cosim_loop_run.argtypes = [ctypes.POINTER(_Loop)]
    lib.cosim_loop_crash_note.restype = None
    lib.cosim_loop_crash_note.argtypes = [ctypes.c_int]
    version = lib.cosim_loop_abi_version()
    sizes = [lib.cosim_loop_sizeof(i) for i in range(len(_STRUCTS))]
    if version != ABI_VERSION or sizes != [ctypes.sizeof(s) for s in _STRUCTS]:
        _library = (None, f"{path} is of another version (ABI {version}, sizes {sizes}): rebuild it with "
                          f"cosim build-fmus")
        return _library
    _library = (lib, "")
    return _library


def _address(array: np.ndarray, index: int = 0) -> int:
    return array.ctypes.data + index * array.itemsize


def _array(struct, items: Sequence):
    return (struct * max(len(items), 1))(*items)


# -- the loop ------------------------------------------------------------------------------------

class CompiledLoop:
    """The compiled loop over an initialised algorithm and its recorder (see the module docstring).

    Build it with :func:`plan`; :meth:`run` steps the execution to its end (or until a participant
    asks to terminate), as :meth:`Execution.run`'s Python loop would.
    """

    def __init__(self, library, algorithm, recorder, units: dict[int, CompiledUnit | CompiledSource], start_ticks: int,
                 step_ticks: int, total_steps: int):
        self._run_c = library.cosim_loop_run
        library.cosim_loop_crash_note(-1 if crash_fd is None else crash_fd)
        self.algorithm, self.recorder = algorithm, recorder
        self.units = {i: u for i, u in units.items() if isinstance(u, CompiledUnit)}  # the FMUs
        self._sources = {i: u for i, u in units.items() if isinstance(u, CompiledSource)}
        self._keep: list = []
        self._order: list[int] = [i for i, _, _ in algorithm._steps]
        c_units = [self._unit(i, participant, factor) for i, participant, factor in algorithm._steps]
        self._c_units = _array(_Unit, c_units)
        loop = _Loop(abi_version=ABI_VERSION, n_units=len(c_units), units=ctypes.addressof(self._c_units),
                     start_ticks=start_ticks, step_ticks=step_ticks, k=0, k_end=total_steps)
        snapshot = self._transfers(algorithm._snapshot[0])
        loop.n_snapshot, loop.snapshot = len(algorithm._snapshot[0]), ctypes.addressof(snapshot)
        self._recording(loop)
        self.loop = loop
        self._entry_fill = 0

    def _transfers(self, transfers) -> ctypes.Array:
        algorithm = self.algorithm
        array = _array(_Transfer, [_Transfer(_address(algorithm._outputs[t.source], t.source_index),
                                             _address(algorithm._inputs[t.target], t.target_index),
                                             t.scale, t.offset) for t in transfers])
        self._keep.append(array)
        return array

    def _groups(self, calls: list[GroupCall]) -> ctypes.Array:
        array = _array(_Group, [_Group(g.function, ctypes.addressof(g.vrs), g.n_vr, g.values, g.n,
                                       g.ctype, g.guard_bytes, g.guard_byte) for g in calls])
        self._keep.append(array)
        return array

    def _maps(self, entries) -> ctypes.Array:
        array = _array(_Map, [_Map(g, index, lane) for g, index, lane in entries])
        self._keep.append(array)
        return array

    def _unit(self, i: int, participant, factor: int) -> _Unit:
        algorithm = self.algorithm
        unit = self.units.get(i) or self._sources.get(i)
        inputs, outputs = participant.buffers.inputs, participant.buffers.outputs
        published = algorithm._outputs[i]
        published = _address(published) if published is not outputs and len(outputs) else None
        if unit is None:  # a Python participant: C publishes its outputs of a step of n > 1 steps
            return _Unit(python=1, factor=factor, outputs=_address(outputs) if len(outputs) else None,
                         n_outputs=len(outputs), published=published)
        if isinstance(unit, CompiledSource):
            profiles = _array(_Profile, [_Profile(_address(times), _address(values), len(times), int(step), index)
                                         for times, values, step, index in unit.profiles])
            reals = algorithm._after.get(i, ([], []))[0]
            after = self._transfers(reals)
            self._keep.append(profiles)
            return _Unit(python=0, fmi_version=0, factor=factor, outputs=_address(outputs) if len(outputs) else None,
                         n_outputs=len(outputs), published=published, n_after=len(reals),
                         after=ctypes.addressof(after), n_profiles=len(unit.profiles),
                         profiles=ctypes.addressof(profiles))
        reals = algorithm._after.get(i, ([], []))[0]
        after = self._transfers(reals)
        flags = unit.step_flags
        name = algorithm.names[i]
        labels = [None] + [f"{unit.labels.get(call, 'an FMI call')} of participant '{name}'".encode()
                           for call in (CALL_SET, CALL_DO_STEP, CALL_GET)]
        self._keep.append(labels)
        return _Unit(python=0, fmi_version=unit.fmi_version, factor=factor,
                     check_inputs=int(algorithm._inputs_checked[i]), check_outputs=int(algorithm._checked[i]),
                     component=unit.component, do_step=unit.do_step, event_needed=flags[0], terminate=flags[1],
                     early_return=flags[2], last_time=flags[3], n_set=len(unit.set_groups),
                     n_get=len(unit.get_groups), n_in_map=len(unit.in_map), n_out_map=len(unit.out_map),
                     set=ctypes.addressof(self._groups(unit.set_groups)),
                     get=ctypes.addressof(self._groups(unit.get_groups)),
                     in_map=ctypes.addressof(self._maps(unit.in_map)),
                     out_map=ctypes.addressof(self._maps(unit.out_map)),
                     inputs=_address(inputs), outputs=_address(outputs), n_inputs=len(inputs),
                     n_outputs=len(outputs), published=published,
                     n_after=len(reals), after=ctypes.addressof(after), labels=(ctypes.c_char_p * 4)(*labels))

    def _recording(self, loop: _Loop) -> None:
        recorder, algorithm = self.recorder, self.algorithm
        self._value_kinds = []
        if recorder is None:  # nothing recorded: real_chunk stays NULL
            loop.chunk_rows = 1
            return
        real, value = recorder.chunk_columns()
        index = {n: i for i, n in enumerate(algorithm.names)}
        sources = [_address(algorithm._outputs[index[p]], j) for p, j in real]
        self._real_sources = (ctypes.c_void_p * max(len(sources), 1))(*sources)
        value_sources, codes = [], []
        for participant, j, fmi_type in value:
            unit = self.units[index[participant]]
            group, element = unit.value_slots[j]
            call = unit.get_groups[group]
            value_sources.append(call.values + element * call.itemsize)
            codes.append(call.ctype)
            self._value_kinds.append(fmi_type)
        self._value_sources = (ctypes.c_void_p * max(len(value_sources), 1))(*value_sources)
        self._value_codes = (ctypes.c_int32 * max(len(codes), 1))(*codes)
        chunk = recorder.chunk_buffer()
        self._value_chunk = np.zeros((len(chunk), max(len(value), 1)), dtype=np.int64)
        loop.n_real, loop.n_value = len(real), len(value)
        loop.real_sources = ctypes.addressof(self._real_sources)
        loop.value_sources = ctypes.addressof(self._value_sources)
        loop.value_ctypes = ctypes.addressof(self._value_codes)
        loop.real_chunk, loop.value_chunk = _address(chunk), _address(self._value_chunk)
        loop.chunk_rows = len(chunk)

    # -- stepping --------------------------------------------------------------------------------

    def current_call(self) -> tuple[str, str] | None:
        """``(participant, call)`` the loop is in now (for the run guard), or None."""
        loop = self.loop
        position, call = loop.current_unit, loop.current_call
        if call == CALL_NONE or not 0 <= position < len(self._order):
            return None
        i = self._order[position]
        unit = self.units.get(i)
        return (self.algorithm.names[i], unit.labels.get(call, "an FMI call")) if unit else None

    def live_step(self) -> int:
        """The macro steps completed so far, also while C runs (for the run guard's thread)."""
        return int(self.loop.k)

    def salvage(self) -> None:
        """Hand the rows C recorded since Python last entered it to the recorder (from the run
        guard's thread, while the loop is stuck in an FMU call: it writes no row meanwhile)."""
        self._absorb(self._entry_fill)
        self._entry_fill = int(self.loop.fill)

    def _absorb(self, start: int) -> None:
        """Hand the rows C recorded since ``start`` to the recorder (typed values as Python values)."""
        end = self.loop.fill
        if end == start or self.recorder is None:
            return
        columns = []
        for j, fmi_type in enumerate(self._value_kinds):
            raw = self._value_chunk[start:end, j]
            if fmi_type == "UInt64":
                raw = raw.view(np.uint64)
            columns.append((raw != 0 if fmi_type == "Boolean" else raw).tolist())
        self.recorder.take_rows(end - start, columns)

    def _refresh(self) -> None:
        for unit in self.units.values():
            if unit.refresh_values is not None:
                unit.refresh_values()

    def run(self, execution, progress: Callable[[int], None] | None) -> None:
        """Step ``execution`` from its step count to its end (see :class:`CompiledLoop`)."""
        from cosim.master import calls

        loop, recorder = self.loop, self.recorder
        loop.k = execution.step_count
        loop.progress = execution.live_counter
        loop.stop = ctypes.addressof(shield.STOP_FLAG)
        while True:
            loop.fill = recorder.chunk_fill if recorder is not None else 0
            self._entry_fill = loop.fill
            for unit in self.units.values():
                if unit.mark is not None:
                    unit.mark()
            calls.compiled_probe = self.current_call
            try:
                code = self._run_c(ctypes.byref(loop))
            finally:
                calls.compiled_probe = None
            with shielded():  # counted and recorded together, or neither
                try:
                    self._absorb(self._entry_fill)  # may fail writing a full chunk (a full disk)
                finally:
                    execution.step_count = int(loop.k)  # the steps were taken: counted all the same
            self._refresh()
            if progress is not None:
                progress(execution.step_count)
            if code == DONE:
                return
            if code in (CHUNK_FULL, STOP):
                shield.raise_if_stop_requested()
                continue
            if code == PYTHON_UNIT:
                self._python_unit(execution)
                continue
            if code == STEP_UNRECORDED:
                execution.complete_step(int(loop.k), execution.time_of(int(loop.k) + 1))
                return
            self._stopped(code, execution)

    def _python_unit(self, execution) -> None:
        """Step the Python participant the loop stopped at, as the Python loop would."""
        loop, algorithm = self.loop, self.algorithm
        i, k = self._order[loop.unit], int(loop.k)
        t = execution.time_of(k)
        step = execution.time_of(k + algorithm.decimation[algorithm.names[i]]) - t
        algorithm._step_participant(i, algorithm._plist[i], t, step)
        if algorithm.termination is not None:
            loop.terminated = 1

    def _stopped(self, code: int, execution) -> None:
        """A return that Python must act on: raise, warn, or note a termination; then resume."""
        loop, algorithm = self.loop, self.algorithm
        i = self._order[loop.unit]
        unit = self.units[i]
        k = int(loop.k)
        t = execution.time_of(k)
        factor = algorithm.decimation[algorithm.names[i]]
        if code == ERROR:
            unit.fail(loop.call, loop.group, loop.status, t)
        elif code == OVERRUN:
            unit.overrun(loop.group)
        elif code == NONFINITE_INPUT:
            algorithm._check_finite(i, t, algorithm._inputs[i])
        elif code == NONFINITE_OUTPUT:
            algorithm._check_finite(i, t + (execution.time_of(k + factor) - t))
        elif code in (DISCARD, TERMINATE):
            try:
                unit.discarded(t) if code == DISCARD else unit.terminated()
            except TerminationRequested as request:
                algorithm.termination = algorithm.termination or request
                loop.terminated = 1
        else:
            raise RuntimeError(f"the compiled loop returned {code}")


def _reason(algorithm, observers, manipulators, units, stop_ticks) -> str | None:
    """Why this run cannot use the compiled loop, or None."""
    if algorithm.loop_plan is not None and algorithm.loop_plan.blocks:
        return "participants are iterated as a block (loops: iterate)"
    if algorithm._snapshot[1] or any(plan[1] for plan in algorithm._after.values()):
        return "a connection is not Real to Real (a convert:, a value map, or an integer or Boolean connection)"
    if manipulators:
        return "the execution has manipulators"
    recorders = [o for o in observers if hasattr(o, "chunk_columns")]
    if len(recorders) != len(observers) or len(recorders) > 1:
        return "the observers are not one recorder (or none)"
    if not any(isinstance(u, CompiledUnit) for u in units.values()):
        return "no participant is an FMU the loop can step"
    for i, unit in units.items():
        if isinstance(unit, CompiledUnit) and unit.value_slots and algorithm._outputs[i] is not algorithm._plist[i].buffers.outputs:
            return f"participant '{algorithm.names[i]}' steps every n > 1 steps and has outputs that are not Real"
    index = {n: i for i, n in enumerate(algorithm.names)}
    for participant, _, _ in (recorders[0].chunk_columns()[1] if recorders else ()):
        if index[participant] not in units:
            return f"a recorded column of participant '{participant}' is not a Real value"
    if stop_ticks >= 2 ** 53:
        return "the run is longer than 2^53 ns"
    return None


def plan(algorithm, observers, manipulators, start_ticks: int, step_ticks: int, total_steps: int
         ) -> tuple[CompiledLoop | None, str]:
    """The compiled loop for an initialised run, or ``(None, why not)`` (``COSIM_LOOP`` decides
    between ``auto``, ``python`` and ``compiled``; see the module docstring)."""
    mode = os.environ.get(ENV, "auto").strip().lower() or "auto"
    if mode not in ("auto", "python", "compiled"):
        raise CompiledLoopUnavailable(f"{ENV}={mode!r}: expected auto, python or compiled")
    if mode == "python":
        return None, f"{ENV}=python"
    library, why = load_library()
    units: dict[int, CompiledUnit | CompiledSource] = {}
    if library is not None:
        for i, participant in enumerate(algorithm._plist):
            offer = getattr(participant, "compiled_unit", None)
            unit = offer() if offer is not None else None
            if isinstance(unit, (CompiledUnit, CompiledSource)):
                units[i] = unit
        why = _reason(algorithm, observers, manipulators, units, start_ticks + total_steps * step_ticks)
    if why is not None:
        if mode == "compiled":
            raise CompiledLoopUnavailable(f"{ENV}=compiled, but the compiled loop cannot run this system: {why}")
        return None, why
    recorder = observers[0] if observers else None
    return CompiledLoop(library, algorithm, recorder, units, start_ticks, step_ticks, total_steps), ""
