"""fmpy as the oracle of a Co-Simulation run on cosim's exact time grid.

``fmpy.simulate_fmu`` computes its communication points as ``k * h`` in floating point, which
differs from the nearest double of the decimal ``k * h`` (cosim's and libcosim's grid, counted in
integer nanoseconds) at about a third of the points (``3 * 0.1`` is 0.30000000000000004): a
continuous FMU then differs in the last bits. :func:`cs_on_grid` drives the FMU through fmpy's own
``FMU2Slave`` / ``FMU3Slave`` as ``simulate_fmu`` does (start values before initialisation, the
tolerance of the DefaultExperiment unless given, inputs none), but at ``t_k = k / per_second``
with ``h_k = t_{k+1} - t_k``, so the two can be compared bit for bit.
"""

from __future__ import annotations

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave


def cs_on_grid(fmu, names, steps: int, per_second: int, start_values=None, tolerance=None):
    """Rows [t, *outputs] at t_k = k / per_second, k = 0 .. steps (Float64 / Real outputs)."""
    md = read_model_description(str(fmu))
    fmi3 = md.fmiVersion.startswith("3")
    vr = {v.name: v.valueReference for v in md.modelVariables}
    cls = FMU3Slave if fmi3 else FMU2Slave
    slave = cls(guid=md.instantiationToken if fmi3 else md.guid, unzipDirectory=extract(str(fmu)),
                modelIdentifier=md.coSimulation.modelIdentifier, instanceName="reference")
    slave.instantiate()
    if tolerance is None and md.defaultExperiment is not None and md.defaultExperiment.tolerance:
        tolerance = float(md.defaultExperiment.tolerance)
    stop = steps / per_second
    if not fmi3:
        slave.setupExperiment(tolerance=tolerance, startTime=0.0, stopTime=stop)
    for name, value in (start_values or {}).items():
        (slave.setFloat64 if fmi3 else slave.setReal)([vr[name]], [value])
    if fmi3:
        slave.enterInitializationMode(tolerance=tolerance, startTime=0.0, stopTime=stop)
    else:
        slave.enterInitializationMode()
    slave.exitInitializationMode()
    get = slave.getFloat64 if fmi3 else slave.getReal
    rows = [[0.0, *get([vr[n] for n in names])]]
    for k in range(steps):
        t = k / per_second
        slave.doStep(t, (k + 1) / per_second - t)
        rows.append([(k + 1) / per_second, *get([vr[n] for n in names])])
    slave.terminate()
    slave.freeInstance()
    return np.array(rows)
