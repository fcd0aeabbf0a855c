"""Microseconds per communication step of each plant FMU, FMI 2.0 vs FMI 3.0; and of cosim against
fmpy.simulate_fmu for a Float64 plant, a mixed-type FMU and a Model Exchange FMU.

One step = one set of the inputs (fmi2SetReal / fmi3SetFloat64), one doStep of 10 ms and one get
of the outputs (fmi2GetReal / fmi3GetFloat64), through fmpy's FMU2Slave / FMU3Slave with the
ctypes arrays allocated once. The first input varies (0.01 sin t), the others stay at their start
values. The continuous plants take h / integrator_step RK4 substeps per doStep at their default
integrator_step (1 ms: 10 substeps; VehicleLongitudinalWheel 0.1 ms: 100 substeps). Reports the
best of --repeats runs of --steps steps each.

The second table runs one FMU alone for --steps communication steps of 10 ms, recording every
output, in cosim (``run_system``, in memory) and in ``fmpy.simulate_fmu`` (same grid, same
outputs), and reports the wall time per step, load and initialisation included, best of
--repeats: VehicleLongitudinal (Float64 only), ZooTypes-fmi3 (every FMI 3.0 type; fmpy records
the numeric and Boolean outputs only, cosim also the Strings and Binaries) and ZooBouncingBall as
Model Exchange (CVode in both, rtol 1e-5, with state and time events).

    python bench/fmu_step.py [--steps 10000] [--repeats 5]
"""

from __future__ import annotations

import argparse
import ctypes
import math
import tempfile
import time
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

from cosim.fmubuild import build_all

H = 0.01


def _open(path: Path, workdir: Path):
    md = read_model_description(str(path))
    fmi3 = md.fmiVersion.startswith("3")
    cls = FMU3Slave if fmi3 else FMU2Slave
    fmu = cls(guid=md.guid, unzipDirectory=extract(str(path), unzipdir=str(workdir / path.stem)),
              modelIdentifier=md.coSimulation.modelIdentifier, instanceName="bench")
    fmu.instantiate(loggingOn=False)
    real_inputs = [v for v in md.modelVariables if v.causality == "input" and v.type in ("Real", "Float64")]
    inputs = [v.valueReference for v in real_inputs]
    starts = [float(v.start) for v in real_inputs]  # held at their start values (e.g. road friction mu = 1)
    outputs = [v.valueReference for v in md.modelVariables if v.causality == "output"]
    return fmu, fmi3, inputs, starts, outputs


def _initialize(fmu, fmi3: bool) -> None:
    if fmi3:
        fmu.enterInitializationMode(startTime=0.0)
    else:
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
    fmu.exitInitializationMode()


def time_steps(path: Path, steps: int, repeats: int, workdir: Path) -> float:
    """Best time per step in microseconds."""
    fmu, fmi3, inputs, starts, outputs = _open(path, workdir)
    vr_in = (ctypes.c_uint32 * len(inputs))(*inputs)
    vr_out = (ctypes.c_uint32 * len(outputs))(*outputs)
    values_in = (ctypes.c_double * len(inputs))(*starts)
    values_out = (ctypes.c_double * len(outputs))()
    n_in, n_out = len(inputs), len(outputs)
    c = fmu.component
    best = math.inf
    for _ in range(repeats):
        fmu.reset()
        _initialize(fmu, fmi3)
        t = 0.0
        start = time.perf_counter()
        if fmi3:
            set_, step, get = fmu.fmi3SetFloat64, fmu.fmi3DoStep, fmu.fmi3GetFloat64
            event, terminate, early, last = (ctypes.c_bool(), ctypes.c_bool(), ctypes.c_bool(), ctypes.c_double())
            refs = (ctypes.byref(event), ctypes.byref(terminate), ctypes.byref(early), ctypes.byref(last))
            for k in range(steps):
                values_in[0] = 0.01 * math.sin(k * H)
                set_(c, vr_in, n_in, values_in, n_in)
                step(c, t, H, True, *refs)
                get(c, vr_out, n_out, values_out, n_out)
                t = (k + 1) * H
        else:
            set_, step, get = fmu.fmi2SetReal, fmu.fmi2DoStep, fmu.fmi2GetReal
            for k in range(steps):
                values_in[0] = 0.01 * math.sin(k * H)
                set_(c, vr_in, n_in, values_in)
                step(c, t, H, 1)
                get(c, vr_out, n_out, values_out)
                t = (k + 1) * H
        best = min(best, (time.perf_counter() - start) / steps * 1e6)
    fmu.terminate()
    fmu.freeInstance()
    return best


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=10_000)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args(argv)
    results = build_all()
    fmus = {r.path.stem: r.path for r in results if r.group == "plant"}
    zoo = {r.path.stem: r.path for r in results if r.group == "zoo"}
    plants = sorted({stem.removesuffix("-fmi3") for stem in fmus})
    print(f"us per step (set inputs + doStep {H * 1e3:g} ms + get outputs), best of {args.repeats} x {args.steps} steps")
    print(f"{'plant':26s} {'FMI 2.0':>10s} {'FMI 3.0':>10s} {'FMI3/FMI2':>10s}")
    with tempfile.TemporaryDirectory() as tmp:
        for plant in plants:
            t2 = time_steps(fmus[plant], args.steps, args.repeats, Path(tmp))
            t3 = time_steps(fmus[plant + "-fmi3"], args.steps, args.repeats, Path(tmp))
            print(f"{plant:26s} {t2:10.2f} {t3:10.2f} {t3 / t2:10.2f}")
    print()
    print(f"us per communication step of {H * 1e3:g} ms, one FMU recording every output, {args.steps} steps, "
          f"best of {args.repeats}")
    print(f"{'FMU':34s} {'cosim':>10s} {'fmpy':>10s} {'cosim/fmpy':>11s}")
    for label, path, interface in (("VehicleLongitudinal (Float64)", fmus["VehicleLongitudinal"], "co-simulation"),
                                   ("ZooTypes-fmi3 (every type)", zoo["ZooTypes-fmi3"], "co-simulation"),
                                   ("ZooBouncingBall (Model Exchange)", zoo["ZooBouncingBall"], "model-exchange")):
        ours, theirs = compare_with_fmpy(path, interface, args.steps, args.repeats)
        print(f"{label:34s} {ours:10.2f} {theirs:10.2f} {ours / theirs:11.2f}")
    return 0


def compare_with_fmpy(path: Path, interface: str, steps: int, repeats: int) -> tuple[float, float]:
    """(cosim, fmpy.simulate_fmu) wall time per step in microseconds, best of ``repeats``."""
    from fmpy import simulate_fmu

    from cosim.runner import run_system
    from cosim.scenario import parse_run_text
    from cosim.system import build_system

    stop = steps * H
    text = (f"time: {{start: 0, stop: {stop!r}, step: {H}}}\nparticipants:\n"
            f"  p: {{fmu: '{path}', interface: {interface}}}\n")
    fmi_type = "CoSimulation" if interface == "co-simulation" else "ModelExchange"
    best_ours = best_theirs = math.inf
    for _ in range(repeats):
        started = time.perf_counter()
        result = run_system(build_system(parse_run_text(text, "bench.yaml")))
        best_ours = min(best_ours, time.perf_counter() - started)
        assert result.ok, result.error
        started = time.perf_counter()
        simulate_fmu(str(path), fmi_type=fmi_type, stop_time=stop, output_interval=H)
        best_theirs = min(best_theirs, time.perf_counter() - started)
    return best_ours / steps * 1e6, best_theirs / steps * 1e6


if __name__ == "__main__":
    raise SystemExit(main())
