"""Signal sources: time profiles as participants with outputs only.

A source publishes, at every communication point t, the value of each of its signals at t. The
profiles are

* ``piecewise_linear``: linear interpolation between ``(times[i], values[i])``, held constant
  before the first and after the last point;
* ``step``: zero-order hold, right-continuous: ``values[i]`` on ``[times[i], times[i+1])``;
* ``constant``: one value;
* ``csv``: a column of a CSV table over a time column, interpolated ``linear`` or ``step``.

Sources have no inputs, so nothing depends on them within a time instant; after ``do_step(t, h)``
their outputs hold the values at ``t + h``.
"""

from __future__ import annotations

import bisect
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from cosim.master.participant import Buffers, Variable
from cosim.master.time import TICKS_PER_SECOND, to_seconds

Interpolation = Literal["linear", "step"]


@dataclass(frozen=True)
class Profile:
    """A scalar function of time given by breakpoints: ``times`` [s] strictly increasing."""

    times: np.ndarray
    values: np.ndarray
    interpolation: Interpolation = "linear"

    def __post_init__(self):
        times = np.asarray(self.times, dtype=float)
        values = np.asarray(self.values, dtype=float)
        if times.ndim != 1 or times.shape != values.shape or times.size == 0:
            raise ValueError(f"times and values must be non-empty lists of equal length "
                             f"(got {times.size} times and {values.size} values)")
        if np.any(np.diff(times) <= 0):
            raise ValueError("times must be strictly increasing")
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


def constant(value: float) -> Profile:
    """A profile that is ``value`` at all times."""
    return Profile(np.array([0.0]), np.array([float(value)]), "step")


def read_csv_profile(path: Path, column: str, time_column: str = "time",
                     interpolation: Interpolation = "linear") -> Profile:
    """Read one column of a CSV table as a profile; ValueError naming the file on problems."""
    import pandas as pd

    try:
        table = pd.read_csv(path)
    except FileNotFoundError:
        raise ValueError(f"CSV file not found: {path}") from None
    except Exception as exc:
        raise ValueError(f"cannot read CSV file {path}: {exc}") from exc
    for name in (time_column, column):
        if name not in table.columns:
            raise ValueError(f"{path} has no column '{name}' (columns: {', '.join(map(str, table.columns))})")
    try:
        return Profile(table[time_column].to_numpy(float), table[column].to_numpy(float), interpolation)
    except ValueError as exc:
        raise ValueError(f"{path}: column '{column}' over '{time_column}': {exc}") from exc


class SourceParticipant:
    """Outputs given as functions of time (:class:`Profile`), one output per signal."""

    outputs_always_finite = True  # profiles are checked finite on construction

    def __init__(self, name: str, profiles: Mapping[str, Profile],
                 units: Mapping[str, str] | None = None, descriptions: Mapping[str, str] | None = None):
        self.name = name
        self.profiles = dict(profiles)
        units = units or {}
        descriptions = descriptions or {}
        self.inputs: dict[str, Variable] = {}
        self.outputs = {
            key: Variable(key, "output", "Real", units.get(key, ""), descriptions.get(key, ""),
                          start=profile(0.0), variability="continuous", depends_on=())
            for key, profile in self.profiles.items()
        }
        self.buffers = Buffers([], [])
        self._exposed: list[Profile] = []

    def expose(self, inputs: Sequence[str], outputs: Sequence[str]) -> None:
        if inputs:
            raise ValueError(f"source '{self.name}' has no inputs")
        self.buffers = Buffers([], outputs)
        self._exposed = [self.profiles[n] for n in outputs]

    def _evaluate(self, t: float) -> None:
        out = self.buffers.outputs
        for i, profile in enumerate(self._exposed):
            out[i] = profile(t)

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
