"""Signal sources: time profiles as participants with outputs only.

A source publishes, at every communication point t, the value of each of its signals at t. The
profiles are

* ``piecewise_linear``: linear interpolation between ``(times[i], values[i])``, held constant
  before the first and after the last point;
* ``step``: zero-order hold, right-continuous: ``values[i]`` on ``[times[i], times[i+1])``;
* ``constant``: one value;
* ``csv``: a column of a CSV table over a time column, interpolated ``linear`` or ``step``.

Times must not decrease. A repeated time is a step at that instant, as the FMI Cross-Check rules
write one in an input file: before it the signal has the left value (the limit of the
interpolation), from it on the right value (the last sample at that time). Real signals
interpolate as their profile says; signals of every other type (integers, booleans,
enumerations, strings) hold their last sample (:class:`HeldProfile`), with exact values.

Sources have no inputs, so nothing depends on them within a time instant; after ``do_step(t, h)``
their outputs hold the values at ``t + h``.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Literal

import numpy as np

from cosim.master.participant import Buffers, Variable
from cosim.master.time import TICKS_PER_SECOND, to_seconds

Interpolation = Literal["linear", "step"]


@dataclass(frozen=True)
class Profile:
    """A Real function of time given by breakpoints: ``times`` [s] non-decreasing (a repeated time
    is a step: the left value before it, the right one from it on)."""

    times: np.ndarray
    values: np.ndarray
    interpolation: Interpolation = "linear"

    def __post_init__(self):
        times = np.asarray(self.times, dtype=float)
        values = np.asarray(self.values, dtype=float)
        if times.ndim != 1 or times.shape != values.shape or times.size == 0:
            raise ValueError(f"times and values must be non-empty lists of equal length "
                             f"(got {times.size} times and {values.size} values)")
        if np.any(np.diff(times) < 0):
            raise ValueError("times must not decrease (a repeated time is a step at that instant)")
        if not (np.all(np.isfinite(times)) and np.all(np.isfinite(values))):
            raise ValueError("times and values must be finite numbers")
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "values", values)
        # Python lists: bisect on a list is several times faster than numpy for one scalar.
        object.__setattr__(self, "_t", times.tolist())
        object.__setattr__(self, "_v", values.tolist())

    def __call__(self, t: float) -> float:
        times, values = self._t, self._v
        if len(times) == 1 or t <= times[0]:
            return values[0]
        if t >= times[-1]:
            return values[-1]
        i = bisect.bisect_right(times, t)  # times[i-1] <= t < times[i]
        if self.interpolation == "step":
            return values[i - 1]
        t0, t1 = times[i - 1], times[i]
        return values[i - 1] + (values[i] - values[i - 1]) * ((t - t0) / (t1 - t0))


@dataclass(frozen=True)
class HeldProfile:
    """A value of any type held from each breakpoint on (right-continuous), exact: for integers,
    booleans, enumerations and strings. ``times`` [s] non-decreasing; before the first
    breakpoint the first value holds."""

    times: tuple[float, ...]
    values: tuple

    def __post_init__(self):
        times = [float(t) for t in self.times]
        if not times or len(times) != len(self.values):
            raise ValueError(f"times and values must be non-empty lists of equal length "
                             f"(got {len(times)} times and {len(self.values)} values)")
        if any(b < a for a, b in zip(times, times[1:])) or not all(np.isfinite(times)):
            raise ValueError("times must be finite and must not decrease (a repeated time is a step at that instant)")
        object.__setattr__(self, "times", tuple(times))
        object.__setattr__(self, "values", tuple(self.values))

    def __call__(self, t: float):
        i = bisect.bisect_right(self.times, t)
        return self.values[max(i - 1, 0)]


def constant(value: float) -> Profile:
    """A profile that is ``value`` at all times."""
    return Profile(np.array([0.0]), np.array([float(value)]), "step")


def typed_values(values, fmi_type: str, where: str) -> tuple:
    """``values`` as exact values of ``fmi_type`` (booleans also from 0 / 1 and "true" / "false",
    as the FMI Cross-Check's input files write them); ValueError naming ``where`` otherwise."""
    from cosim.master.values import FMI_TYPES, exact_value, value_problem

    kind = FMI_TYPES[fmi_type].kind
    result = []
    for i, value in enumerate(values):
        if hasattr(value, "item"):  # a numpy scalar
            value = value.item()
        if kind == "Boolean" and not isinstance(value, bool):
            text = str(value).strip().lower()
            if text in ("0", "1", "0.0", "1.0", "true", "false"):
                value = text in ("1", "1.0", "true")
        problem = value_problem(fmi_type, value)
        if problem:
            raise ValueError(f"{where}: value {i + 1}: {problem} ({fmi_type})")
        result.append(exact_value(fmi_type, value))
    return tuple(result)


def read_csv_profile(path: Path, column: str, time_column: str = "time",
                     interpolation: Interpolation = "linear", fmi_type: str = "Float64"):
    """Read one column of a CSV table as a profile of ``fmi_type`` (a :class:`Profile` for Real
    types, else a :class:`HeldProfile`); ValueError naming the file on problems.

    The table is read with the ``csv`` module (no pandas: a run starts faster) and kept per
    process while the file is unchanged, so the columns of one road file and the runs of a sweep
    read it once. A Real field that is empty is NaN (as pandas reads it), and then refused."""
    from cosim.master.values import FMI_TYPES

    real = FMI_TYPES[fmi_type].kind == "Real"
    header, columns = _csv_table(Path(path))
    for name in (time_column, column):
        if name not in header:
            raise ValueError(f"{path} has no column '{name}' (columns: {', '.join(header)})")
    try:
        times = _floats(columns[header.index(time_column)])
        values = columns[header.index(column)]
        if real:
            return Profile(times, _floats(values), interpolation)
        raw = [_exact_text(v, FMI_TYPES[fmi_type].kind) for v in values]
        return HeldProfile(tuple(times), typed_values(raw, fmi_type, f"{path}: column '{column}'"))
    except ValueError as exc:
        raise ValueError(f"{path}: column '{column}' over '{time_column}': {exc}") from exc


def _floats(fields: Sequence[str]) -> np.ndarray:
    """CSV fields as float64 (an empty field is NaN); ValueError naming the first that is not a number."""
    try:
        return np.array([float(f) if f.strip() else math.nan for f in fields], dtype=float)
    except ValueError:
        bad = next(f for f in fields if f.strip() and not _is_number(f))
        raise ValueError(f"could not convert string to float: {bad!r}") from None


def _is_number(text: str) -> bool:
    try:
        float(text)
        return True
    except ValueError:
        return False


def _csv_table(path: Path) -> tuple[list[str], list[list[str]]]:
    """(header, columns as lists of fields) of a CSV file, cached while its size and mtime stay."""
    try:
        stat = path.stat()
    except FileNotFoundError:
        raise ValueError(f"CSV file not found: {path}") from None
    except OSError as exc:
        raise ValueError(f"cannot read CSV file {path}: {exc}") from exc
    return _read_csv_table(str(path.resolve()), stat.st_size, stat.st_mtime_ns)


@lru_cache(maxsize=16)
def _read_csv_table(path: str, size: int, mtime_ns: int) -> tuple[list[str], list[list[str]]]:
    import csv

    try:
        with open(path, newline="", encoding="utf-8-sig") as stream:
            rows = [row for row in csv.reader(stream) if row]
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise ValueError(f"cannot read CSV file {path}: {exc}") from exc
    if not rows:
        raise ValueError(f"cannot read CSV file {path}: it is empty")
    header = [h.strip() for h in rows[0]]
    width = len(header)
    for number, row in enumerate(rows[1:], start=2):
        if len(row) != width:
            raise ValueError(f"cannot read CSV file {path}: line {number} has {len(row)} fields, the header {width}")
    return header, [list(column) for column in zip(*rows[1:])] if len(rows) > 1 else [[] for _ in header]


def _exact_text(value, kind: str):
    """A CSV field read as text: an integer exactly (int('18446744073709551615')), others as they are."""
    if kind in ("Integer", "Enumeration") and isinstance(value, str):
        text = value.strip()
        try:
            return int(text)
        except ValueError:
            try:
                number = float(text)
            except ValueError:
                return text
            return int(number) if number.is_integer() else number
    return value


class SourceParticipant:
    """Outputs given as functions of time (:class:`Profile`, :class:`HeldProfile`), one output per
    signal; ``types`` gives a signal's FMI type (default Float64)."""

    outputs_always_finite = True  # profiles are checked finite on construction

    def __init__(self, name: str, profiles: Mapping[str, Profile | HeldProfile],
                 units: Mapping[str, str] | None = None, descriptions: Mapping[str, str] | None = None,
                 types: Mapping[str, str] | None = None):
        from cosim.master.values import FMI_TYPES

        self.name = name
        self.profiles = dict(profiles)
        units = units or {}
        descriptions = descriptions or {}
        types = types or {}
        self.inputs: dict[str, Variable] = {}
        self.outputs = {}
        for key, profile in self.profiles.items():
            fmi_type = types.get(key, "Float64")
            kind = FMI_TYPES[fmi_type].kind
            self.outputs[key] = Variable(
                key, "output", kind, units.get(key, ""), descriptions.get(key, ""), start=profile(0.0),
                variability="continuous" if kind == "Real" and isinstance(profile, Profile) else "discrete",
                depends_on=(), fmi_type=fmi_type)
        self.buffers = Buffers([], [])
        self._exposed: list[tuple[Profile | HeldProfile, str, int]] = []

    def expose(self, inputs: Sequence[str], outputs: Sequence[str]) -> None:
        if inputs:
            raise ValueError(f"source '{self.name}' has no inputs")
        self.buffers = Buffers([], outputs, output_kinds={n: self.outputs[n].type for n in outputs})
        self._exposed = [(self.profiles[n], *self.buffers.output_slot(n)) for n in outputs]

    def _evaluate(self, t: float) -> None:
        real, values = self.buffers.outputs, self.buffers.output_values
        for profile, lane, index in self._exposed:
            if lane == "real":
                real[index] = profile(t)
            else:
                values[index] = profile(t)

    def compiled_unit(self):
        """This source's part in the compiled stepping loop (:mod:`cosim.master.compiled`): its
        Real profiles, or None when a signal is not one (a typed, held profile)."""
        from cosim.master.compiled import CompiledSource

        profiles = []
        for profile, lane, index in self._exposed:
            if lane != "real" or not isinstance(profile, Profile):
                return None
            profiles.append((profile.times, profile.values, profile.interpolation == "step", index))
        return CompiledSource(profiles)

    def setup(self, start_time: float, stop_time: float | None) -> None:
        self._evaluate(start_time)

    def set_inputs(self, values: np.ndarray) -> None:
        pass

    def get_outputs(self) -> np.ndarray:
        return self.buffers.outputs

    def start(self) -> None:
        pass

    def do_step(self, t: float, h: float) -> None:
        # t + h in floating point can fall one ulp short of the next grid point, which would
        # switch a step profile one step late: snap to the nanosecond grid (cosim.master.time).
        self._evaluate(to_seconds(round(t * TICKS_PER_SECOND) + round(h * TICKS_PER_SECOND)))

    def terminate(self) -> None:
        pass
