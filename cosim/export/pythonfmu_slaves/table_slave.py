"""Time tables (a cosim source participant) as an FMI 2.0 Co-Simulation slave (pythonfmu).

Packaged by :mod:`cosim.export.table_fmu` (``cosim export-ssp`` turns every ``source:`` participant into
one such FMU). ``resources/table.json`` lists the signals: name, unit, breakpoints and
interpolation (``linear``: linear between breakpoints, held before the first and after the last;
``step``: zero-order hold, right-continuous). This module needs only the standard library and
pythonfmu's Python half, which is inside the FMU; it does not need cosim.

Semantics are those of cosim's source participant (:mod:`cosim.participants.sources`): after initialization the
outputs hold the values at the start time; after ``fmi2DoStep(t, h)`` the values at ``t + h``.
The time is computed as cosim computes it: ``t`` and ``h`` are rounded to whole nanoseconds and
added as integers (cosim and libcosim count time in integer nanoseconds; Ecos accumulates
``t += h`` in double and drifts by round-off), so the table is evaluated exactly on the
nanosecond grid in every importer and a step breakpoint never switches one communication step
early or late.

A decimated source (``step: n T_s`` in the run file; ``hold`` in ``table.json``, seconds) holds its
values for ``hold`` seconds, as cosim's decimated participant publishes them: after a step to
``t + h`` the outputs are the values at the last instant ``start + k hold <= t + h``, whatever
step size the importer uses.
"""

from __future__ import annotations

import bisect
import json
from pathlib import Path
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability
from pythonfmu.enums import Fmi2Initial
from pythonfmu.variables import Real, ScalarVariable

CONFIG_FILE = "table.json"
NS_PER_S = 10**9


def xs_double(value) -> str:
    """A Real as an ``xs:double`` literal: ``repr`` when finite, else ``INF``, ``-INF``, ``NaN``
    (a copy of ``cosim.documents.xsd.xs_double``: this module runs without cosim; the tests check both agree)."""
    value = float(value)
    if value != value:
        return "NaN"
    if value in (float("inf"), float("-inf")):
        return "INF" if value > 0 else "-INF"
    return repr(value)


def _seconds(value: float) -> float:
    return round(float(value) * NS_PER_S) / NS_PER_S


def _grid_sum(t: float, h: float) -> float:
    """``t + h`` on the nanosecond grid, as cosim.participants.sources evaluates its profiles."""
    return (round(float(t) * NS_PER_S) + round(float(h) * NS_PER_S)) / NS_PER_S


class _Table:
    """The same arithmetic as ``cosim.participants.sources.Profile.__call__`` (bit for bit)."""

    def __init__(self, times, values, interpolation):
        self.times = [float(t) for t in times]
        self.values = [float(v) for v in values]
        self.step = interpolation == "step"

    def __call__(self, t: float) -> float:
        times, values = self.times, self.values
        if len(times) == 1 or t <= times[0]:
            return values[0]
        if t >= times[-1]:
            return values[-1]
        i = bisect.bisect_right(times, t)
        if self.step:
            return values[i - 1]
        t0, t1 = times[i - 1], times[i]
        return values[i - 1] + (values[i] - values[i - 1]) * ((t - t0) / (t1 - t0))


class _Real(Real):
    def __init__(self, name, start=None, unit="", **kwargs):
        super().__init__(name, start=start, **kwargs)
        self.unit = unit

    def to_xml(self) -> Element:
        parent = ScalarVariable.to_xml(self)
        attrib = {}
        if self.unit:
            attrib["unit"] = self.unit
        if self.start is not None:
            attrib["start"] = xs_double(self.start)
        SubElement(parent, "Real", attrib)
        return parent


class CosimTableSlave(Fmi2Slave):
    """Generic slave; the packaged module subclasses it under the FMU's model identifier."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        resources = Path(self.resources) if self.resources else Path(__file__).parent
        config = json.loads((resources / CONFIG_FILE).read_text(encoding="utf-8"))
        self.description = config["description"]
        self.author = "cosim"
        self.version = config["cosim_version"]
        self._tables = {}
        self._values = {}
        self._units = []
        self._hold_ns = round(float(config.get("hold") or 0.0) * NS_PER_S)
        self._start_ns = 0
        for signal in config["signals"]:
            name = signal["name"]
            table = _Table(signal["times"], signal["values"], signal["interpolation"])
            self._tables[name] = table
            self._values[name] = table(0.0)
            if signal["unit"]:
                self._units.append(signal["unit"])
            self.register_variable(_Real(
                name, start=self._values[name], unit=signal["unit"], causality=Fmi2Causality.output,
                variability=Fmi2Variability.continuous, initial=Fmi2Initial.exact,
                description=signal.get("description") or None,
                getter=lambda name=name: self._values[name]), nested=False)

    def to_xml(self, model_options=None):
        root = super().to_xml(model_options or {})
        units = sorted(set(self._units))
        if units:
            definitions = Element("UnitDefinitions")
            for unit in units:
                SubElement(definitions, "Unit", {"name": unit})
            position = [child.tag for child in root].index("CoSimulation") + 1
            root.insert(position, definitions)
        return root

    def _evaluate(self, t: float) -> None:
        for name, table in self._tables.items():
            self._values[name] = table(t)

    def setup_experiment(self, start_time, stop_time, tolerance):
        self._start_ns = round(float(start_time) * NS_PER_S)
        self._evaluate(_seconds(start_time))

    def do_step(self, current_time, step_size):
        if self._hold_ns <= 0:
            self._evaluate(_grid_sum(current_time, step_size))
            return True
        end_ns = round(float(current_time) * NS_PER_S) + round(float(step_size) * NS_PER_S)
        held_ns = self._start_ns + (end_ns - self._start_ns) // self._hold_ns * self._hold_ns
        self._evaluate(held_ns / NS_PER_S)
        return True
