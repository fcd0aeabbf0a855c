"""A cosim controller as an FMI 2.0 Co-Simulation slave (pythonfmu).

Packaged by ``cosim export-controller``. The FMU's ``resources/controller.json`` names the
registered controller and lists its inputs, outputs and parameters (FMI names, types, units and
start values); this module registers exactly those variables. At instantiation it checks that the
hosting Python has cosim's ``controllers`` package and that the controller is registered, and
fails with a message saying so otherwise. At the end of initialization mode it builds the
controller from the parameter values (``controllers.make_config`` checks names and types), so
parameters are ``fixed``: set them before ``fmi2ExitInitializationMode``.

``fmi2DoStep(t, h)`` calls ``controller.step(t, inputs)`` at every sample instant
``start + k sample_period`` (``start`` from ``fmi2SetupExperiment``) and holds the outputs in
between, exactly like cosim's controller participant. The communication step must divide the
sample period: the first ``fmi2DoStep`` refuses (logged, fmi2Error) a step that does not, rather
than sample off the grid. ``t`` and ``h`` are rounded to the nanosecond first, so importers that
accumulate time in floating point (Ecos: ``t += h``) sample at the same instants as those
counting integer nanoseconds (libcosim, cosim).
"""

from __future__ import annotations

import json
import traceback
from pathlib import Path
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability
from pythonfmu.enums import Fmi2Initial, Fmi2Status
from pythonfmu.variables import Boolean, Integer, Real, ScalarVariable, String

CONFIG_FILE = "controller.json"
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


class _Real(Real):
    """A Real that writes its start value exactly (repr) and its unit."""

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


class CosimControllerSlave(Fmi2Slave):
    """Generic slave; the packaged module subclasses it under the FMU's model identifier."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        resources = Path(self.resources) if self.resources else Path(__file__).parent
        self._interface = json.loads((resources / CONFIG_FILE).read_text(encoding="utf-8"))
        interface = self._interface
        self.description = interface["description"]
        self.author = "cosim"
        self.version = interface["cosim_version"]
        self._controller_name = interface["controller"]
        self._spec = self._check_host(interface)
        self._values: dict[str, object] = {}
        self._units: list[str] = []
        for p in interface["parameters"]:
            self._register(p["fmi_name"], p["fmi_type"], p["start"], Fmi2Causality.parameter,
                           Fmi2Variability.fixed, p["description"], p.get("unit", ""), Fmi2Initial.exact)
        for s in interface["inputs"]:
            self._register(s["fmi_name"], "Real", s["start"], Fmi2Causality.input,
                           Fmi2Variability.continuous, s["description"], s["unit"], None)
        for s in interface["outputs"]:
            self._register(s["fmi_name"], "Real", s["start"], Fmi2Causality.output,
                           Fmi2Variability.discrete, s["description"], s["unit"], Fmi2Initial.exact)
        self._controller = None
        self._start_ns = 0
        self._next_ns: int | None = None
        self._sample_ns = 0

    # -- host check ----------------------------------------------------------------------------
    def _check_host(self, interface):
        what = (f"FMU '{interface['model_name']}' runs the cosim controller "
                f"'{interface['controller']}' in the importing tool's Python")
        distribution = interface.get("distribution", "cosim-fmu")
        need = (f"it needs a Python >= 3.11 with cosim {interface['cosim_version']} (or newer) installed: "
                f"pip install {distribution} (not 'cosim', an unrelated project on PyPI); it brings the "
                f"packages 'controllers', numpy, scipy, osqp")
        try:
            import controllers
        except Exception as exc:  # noqa: BLE001 - ImportError, or a broken numpy/osqp installation
            message = f"{what}, and {need}: importing 'controllers' failed: {type(exc).__name__}: {exc}"
            self.log(message, Fmi2Status.fatal)
            raise RuntimeError(message) from None
        try:
            return controllers.spec(interface["controller"])
        except KeyError as exc:
            message = (f"{what}, but the installed cosim has no such controller ({exc.args[0]}); "
                       f"{need}")
            self.log(message, Fmi2Status.fatal)
            raise RuntimeError(message) from None

    # -- variables -----------------------------------------------------------------------------
    def _register(self, name, fmi_type, start, causality, variability, description, unit, initial):
        self._values[name] = start
        if unit:
            self._units.append(unit)

        def getter(name=name):
            return self._values[name]

        def setter(value, name=name):
            self._values[name] = value

        common = {"causality": causality, "variability": variability, "description": description or None,
                  "initial": initial, "getter": getter, "setter": setter}
        if fmi_type == "Real":
            var = _Real(name, start=start, unit=unit, **common)
        elif fmi_type == "Integer":
            var = Integer(name, start=start, **common)
        elif fmi_type == "Boolean":
            var = Boolean(name, start=start, **common)
        else:
            var = String(name, start=start, **common)
        self.register_variable(var, nested=False)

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

    # -- life cycle ----------------------------------------------------------------------------
    def setup_experiment(self, start_time, stop_time, tolerance):
        self._start_ns = round(float(start_time) * NS_PER_S)

    def exit_initialization_mode(self):
        # Never raise here: pythonfmu 0.7 turns an exception in this method into fmi2Fatal and
        # leaves the hosting interpreter in a state that later crashes it. The reason is logged
        # now (fmi2Error) and every fmi2DoStep fails with it.
        self._init_error = None
        try:
            import controllers

            values = {}
            for p in self._interface["parameters"]:
                value = self._values[p["fmi_name"]]
                if p["encoding"] == "json":
                    try:
                        value = json.loads(value)
                    except ValueError as exc:
                        raise ValueError(f"parameter '{p['fmi_name']}' must be JSON ({p['description']}), "
                                         f"got {value!r}: {exc}") from None
                values[p["name"]] = value
            config = controllers.make_config(self._spec.config_cls, values)
            self._controller = self._spec.factory(config)
            self._controller.reset()
            self._sample_ns = round(float(self._controller.sample_period) * NS_PER_S)
        except Exception as exc:  # noqa: BLE001 - reported through the FMI logger and doStep
            self._controller = None
            self._init_error = f"controller '{self._controller_name}': invalid parameters: {exc}"
            self.log(self._init_error, Fmi2Status.error)
        self._next_ns = None

    def do_step(self, current_time, step_size):
        if self._controller is None:
            self.log(getattr(self, "_init_error", None) or "fmi2DoStep before initialization finished",
                     Fmi2Status.error)
            return False
        t_ns = round(float(current_time) * NS_PER_S)
        h_ns = round(float(step_size) * NS_PER_S)
        if h_ns > self._sample_ns:
            self.log(f"communication step {step_size} s is longer than the controller's sample_period "
                     f"{self._sample_ns / NS_PER_S} s; use a step that divides the sample period",
                     Fmi2Status.error)
            return False
        if self._next_ns is None:  # the first step: the grid start + k sample_period
            if h_ns <= 0 or self._sample_ns % h_ns:
                self.log(f"communication step {step_size} s does not divide the controller's sample_period "
                         f"{self._sample_ns / NS_PER_S} s: the controller would sample off its grid; use a "
                         f"step that divides the sample period", Fmi2Status.error)
                return False
            self._next_ns = self._start_ns
        if t_ns < self._next_ns:
            return True  # hold the outputs between samples
        inputs = {s["name"]: float(self._values[s["fmi_name"]]) for s in self._interface["inputs"]}
        t = t_ns / NS_PER_S
        try:
            result = self._controller.step(t, inputs)
            for s in self._interface["outputs"]:
                self._values[s["fmi_name"]] = float(result[s["name"]])
        except Exception as exc:  # noqa: BLE001 - reported to the importer as fmi2Error
            self.log(f"controller '{self._controller_name}' failed at t = {t:g} s: "
                     f"{type(exc).__name__}: {exc}\n{traceback.format_exc(limit=3)}", Fmi2Status.error)
            return False
        while self._next_ns <= t_ns:
            self._next_ns += self._sample_ns
        return True
