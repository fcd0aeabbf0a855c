"""Run an .ssp archive in a third-party master: Ecos (ecospy) or libcosim (libcosimpy).

Used by the round-trip tests and ``bench/exchange.py``, and usable on their own::

    from cosim.export.external import run_in_ecos, run_in_libcosim
    ecos = run_in_ecos("out/paper1.ssp", ["plant.v", "mpc.u"])
    lc = run_in_libcosim("out/paper1.ssp", ["plant.v", "mpc.u"])
    ecos.values["plant.v"]          # value after each step (steps 1..N), numpy array

Both importers are Jacobi masters (docs/interop.md): every connection carries one communication
step of delay, so compare with ``cosim run --algorithm jacobi``. The step, start and stop time are
read from the SSD (cosim's annotation, else libcosim's); Ecos needs the name of the parameter
set to apply (cosim writes ``default``) and the step size; libcosim reads both from the file.
Controller and table FMUs in the archive are pythonfmu FMUs: they run in this Python process.
"""

from __future__ import annotations

import time
import zipfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np


@dataclass
class ExternalRun:
    """Values of the requested signals after each of ``steps`` steps, and the wall time [s]."""

    importer: str
    values: dict[str, np.ndarray]
    times: np.ndarray  # the importer's time after each step [s]
    wall_time_s: float
    steps: int


def experiment(ssp: Path | str) -> tuple[float, float, float]:
    """``(start, stop, step)`` of an .ssp (DefaultExperiment and the step annotations)."""
    from cosim.ssp.ssd import read_ssp

    system = read_ssp(Path(ssp))
    if system.step is None or system.stop is None:
        raise ValueError(f"{ssp}: the SSD has no step annotation or no stopTime")
    return system.start, system.stop, system.step


def _steps(start: float, stop: float, step: float) -> int:
    return round((stop - start) / step)


def run_in_ecos(ssp: Path | str, signals: Sequence[str], parameter_set: str = "default",
                steps: int | None = None) -> ExternalRun:
    """Run ``ssp`` in Ecos; ``signals`` as ``component.variable`` (Real)."""
    from ecospy import EcosLib, EcosSimulation

    start, stop, step = experiment(ssp)
    steps = steps if steps is not None else _steps(start, stop, step)
    EcosLib.set_log_level("err")
    values = {s: np.empty(steps) for s in signals}
    times = np.empty(steps)
    keys = [(s, "::".join(s.split(".", 1))) for s in signals]
    wall = time.perf_counter()
    with EcosSimulation(step_size=step, ssp_path=str(ssp)) as sim:
        if not sim.init(start_time=start, parameter_set=parameter_set):
            raise RuntimeError(f"Ecos could not initialise {ssp}: {EcosLib.get_last_error()}")
        for k in range(steps):
            sim.step()
            for signal, key in keys:
                values[signal][k] = sim.get_real(key)
            times[k] = sim.get_time()
        sim.terminate()
    return ExternalRun("Ecos", values, times, time.perf_counter() - wall, steps)


def run_in_libcosim(ssp: Path | str, signals: Sequence[str], steps: int | None = None) -> ExternalRun:
    """Run ``ssp`` in libcosim (step from the SSD's OSP annotation); ``signals`` Real."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    start, stop, step = experiment(ssp)
    steps = steps if steps is not None else _steps(start, stop, step)
    if not zipfile.is_zipfile(ssp):
        raise ValueError(f"{ssp} is not an SSP archive")
    log_output_level(CosimLogLevel.ERROR)
    wall = time.perf_counter()
    execution = CosimExecution.from_ssp_file(str(ssp))
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer=observer)
    wanted: dict[int, list[tuple[str, int]]] = {}
    for signal in signals:
        component, variable = signal.split(".", 1)
        index = execution.slave_index_from_instance_name(component)
        references = {v.name.decode(): v.reference for v in execution.slave_variables(index)}
        wanted.setdefault(index, []).append((signal, references[variable]))
    values = {s: np.empty(steps) for s in signals}
    times = np.empty(steps)
    for k in range(steps):
        if not execution.step():
            raise RuntimeError(f"libcosim failed at step {k} of {ssp}")
        for index, items in wanted.items():
            got = observer.last_real_values(slave_index=index, variable_references=[r for _, r in items])
            for (signal, _), value in zip(items, got):
                values[signal][k] = value
        times[k] = execution.status().current_time * 1e-9
    return ExternalRun("libcosim", values, times, time.perf_counter() - wall, steps)
