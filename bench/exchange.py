"""Wall time of the paper-1 and paper-2 closed loops in cosim, Ecos and libcosim, measured in one run.

The loop is ``scenarios/paper1_adaptive.yaml``: the VehicleLongitudinal FMU, the adaptive
longitudinal MPC and the 100 s road, 1000 communication steps of 0.1 s. It is exported once with
``cosim export-ssp`` (plant FMU + controller FMU + road table FMU) and then run

* in cosim from the YAML (Python controller and source participants), Gauss-Seidel and Jacobi;
* in cosim from the .ssp (the controller and the road as pythonfmu FMUs through fmpy);
* in Ecos (``ecospy``, ``EcosSimulation(ssp_path=...)``), reading plant.v and mpc.u every step;
* in libcosim (``libcosimpy``, ``CosimExecution.from_ssp_file``), the same signals through a
  last-value observer;
* the same four with the **native** controller FMU (``cosim export-controller``: the MPC in C with
  OSQP's generated solver) in place of the Python controller: in cosim from a YAML whose ``mpc``
  participant is that FMU, and from its .ssp in cosim, Ecos and libcosim (the road stays a
  pythonfmu table FMU).

Timed: load + initialisation + 1000 steps + termination (each importer builds its own
instances), best and median of ``--repeat`` runs. In every run the MPC's OSQP solves dominate
with the Python controller (about 14 us of a 120 us step measured by bench/mpc_solve.py); the rest
is each master's overhead plus, for the FMU variants, pythonfmu's FMI <-> Python crossing.

The paper-2 loop is ``scenarios/paper2_lane_change_car.yaml`` (the lateral MPC, the stepper
actuator and the bicycle FMUs, a constant speed source; 2000 steps of 0.01 s, the MPC sampling every
0.1 s), run the same ways; its column compares the lateral position ``plant.Y``.

A first table per loop times the stepping alone (run.json's ``step_time_s``), the Python
controller and the native controller FMU each in cosim's Python loop and in its compiled loop
(``COSIM_LOOP``).

Run: ``python bench/exchange.py [--repeat 5] [--stepping-only]``
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class Loop:
    name: str
    yaml: Path
    controller: str
    compared: str  # the signal whose largest difference to cosim's Jacobi run is reported
    signals: tuple[str, ...]
    echoes: dict


LOOPS = (
    Loop("paper-1 closed loop, 1000 steps of 0.1 s", ROOT / "scenarios" / "paper1_adaptive.yaml", "longitudinal_mpc",
         "plant.v", ("plant.v", "mpc.u"), {"mpc.v_ref": "mpc.v_ref_out", "mpc.theta": "mpc.theta_out",
                                            "mpc.s": "mpc.s_out"}),
    Loop("paper-2 lane change at 10 m/s, 2000 steps of 0.01 s", ROOT / "scenarios" / "paper2_lane_change_car.yaml",
         "lateral_mpc", "plant.Y", ("plant.Y", "mpc.delta_cmd"), {}),
)


def cosim_run(path: Path, algorithm: str, compared: str):
    from cosim.runner import run_system
    from cosim.system import load_run_system

    def run():
        result = run_system(load_run_system(path, algorithm=algorithm))
        assert result.ok, result.error
        return result.frame[compared].to_numpy()[1:]
    return run


def native_yaml(loop: Loop, folder: Path) -> Path:
    """The loop's run file with the mpc participant swapped for the native controller FMU."""
    import yaml

    from cosim.export.native_controller import build_native_controller

    data = yaml.safe_load(loop.yaml.read_text())
    parameters = dict(data["participants"]["mpc"].get("parameters", {}))
    fmu = build_native_controller(loop.controller, folder / f"{loop.yaml.stem}_mpc.fmu", parameters)
    data["participants"]["mpc"] = {"fmu": str(fmu)}
    for participant in data["participants"].values():
        if "fmu" in participant:
            participant["fmu"] = str((loop.yaml.parent / participant["fmu"]).resolve())
        for signal in (participant.get("source") or {}).values():
            if "file" in signal:
                signal["file"] = str(loop.yaml.parent / signal["file"])
    data["record"] = [loop.echoes.get(r, r) for r in data["record"]]
    for key in ("metrics", "output"):
        data.pop(key, None)
    path = folder / f"{loop.yaml.stem}_native.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def ecos(ssp: Path, loop: Loop):
    from cosim.export.external import run_in_ecos

    return lambda: run_in_ecos(ssp, list(loop.signals)).values[loop.compared]


def libcosim(ssp: Path, loop: Loop):
    from cosim.export.external import run_in_libcosim

    return lambda: run_in_libcosim(ssp, list(loop.signals)).values[loop.compared]


def measure(loop: Loop, folder: Path, repeat: int) -> list[tuple]:
    import numpy as np

    from cosim.export.ssp import export_ssp

    ssp = export_ssp(loop.yaml, folder / f"{loop.yaml.stem}.ssp").path
    native = native_yaml(loop, folder)
    native_ssp = export_ssp(native, folder / f"{loop.yaml.stem}_native.ssp").path
    c = loop.compared
    cases = [
        ("cosim", "YAML, Python controller + source, gauss-seidel", cosim_run(loop.yaml, "gauss-seidel", c)),
        ("cosim", "YAML, Python controller + source, jacobi", cosim_run(loop.yaml, "jacobi", c)),
        ("cosim", ".ssp, controller FMU + table FMU, gauss-seidel", cosim_run(ssp, "gauss-seidel", c)),
        ("cosim", ".ssp, controller FMU + table FMU, jacobi", cosim_run(ssp, "jacobi", c)),
        ("Ecos", ".ssp, controller FMU + table FMU (Jacobi)", ecos(ssp, loop)),
        ("libcosim", ".ssp, controller FMU + table FMU (Jacobi)", libcosim(ssp, loop)),
        ("cosim", "YAML, native controller FMU + source, jacobi", cosim_run(native, "jacobi", c)),
        ("cosim", ".ssp, native controller FMU + table FMU, jacobi", cosim_run(native_ssp, "jacobi", c)),
        ("Ecos", ".ssp, native controller FMU + table FMU (Jacobi)", ecos(native_ssp, loop)),
        ("libcosim", ".ssp, native controller FMU + table FMU (Jacobi)", libcosim(native_ssp, loop)),
    ]
    reference = cosim_run(loop.yaml, "jacobi", c)()
    rows = []
    for master, what, run in cases:
        run()  # warm-up: imports, first FMU load
        times = []
        for _ in range(repeat):
            start = time.perf_counter()
            values = run()
            times.append(time.perf_counter() - start)
        rows.append((master, what, min(times), statistics.median(times), float(np.max(np.abs(values - reference)))))
    return rows


def stepping_time(path: Path, loop_engine: str) -> float:
    """Seconds of stepping alone (run.json's ``step_time_s``: after initialisation, before
    termination) of a run in cosim with ``COSIM_LOOP=loop_engine``."""
    import os

    from cosim.runner import run_system
    from cosim.system import load_run_system

    os.environ["COSIM_LOOP"] = loop_engine
    try:
        result = run_system(load_run_system(path, algorithm="jacobi"))
    finally:
        os.environ.pop("COSIM_LOOP", None)
    assert result.ok, result.error  # noqa: S101 - the benchmark measured a run that worked
    assert result.metadata["loop"]["engine"] == loop_engine, result.metadata["loop"]  # noqa: S101
    return result.metadata["step_time_s"]


def stepping_table(loop: Loop, folder: Path, repeat: int) -> None:
    """The stepping alone, Python loop against the compiled loop, Python vs native controller."""
    native = native_yaml(loop, folder)
    rows = []
    for what, path in (("Python controller", loop.yaml), ("native controller FMU", native)):
        for engine in ("python", "compiled"):
            stepping_time(path, engine)  # warm-up
            rows.append((what, engine, min(stepping_time(path, engine) for _ in range(repeat))))
    base = rows[0][2]
    print(f"{loop.name}: stepping only (run.json step_time_s), jacobi, best of {repeat}")
    print()
    print("| controller | stepping loop | stepping [ms] | speed-up vs Python controller, Python loop |")
    print("|---|---|---:|---:|")
    for what, engine, seconds in rows:
        print(f"| {what} | {engine} | {seconds * 1e3:.1f} | {base / seconds:.1f} |")
    print()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--stepping-only", action="store_true", help="only the stepping-time tables")
    args = parser.parse_args()

    from cosim.fmubuild import build_all

    build_all()
    folder = Path(tempfile.mkdtemp(prefix="bench-exchange-"))
    for loop in LOOPS:
        stepping_table(loop, folder, args.repeat)
        if args.stepping_only:
            continue
        rows = measure(loop, folder, args.repeat)
        steps = 1000 if "paper-1" in loop.name else 2000
        print(f"{loop.name}, best / median of {args.repeat} runs")
        print()
        print(f"| master | run | best [s] | median [s] | per step [ms] | max abs d{loop.compared} vs cosim jacobi |")
        print("|---|---|---|---|---|---|")
        for master, what, best, median, difference in rows:
            print(f"| {master} | {what} | {best:.3f} | {median:.3f} | {best / steps * 1e3:.3f} | {difference:.1e} |")
        print()


if __name__ == "__main__":
    main()
