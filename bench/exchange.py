"""Wall time of the paper-1 closed loop in cosim, in Ecos and in libcosim, measured in one run.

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

Run: ``python bench/exchange.py [--repeat 5]``
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
YAML = ROOT / "scenarios" / "paper1_adaptive.yaml"
SIGNALS = ["plant.v", "mpc.u"]


def cosim_yaml(algorithm: str):
    from cosim.runner import run_system
    from cosim.scenario import load_run
    from cosim.system import build_system

    def run():
        result = run_system(build_system(replace(load_run(YAML), algorithm=algorithm)))
        assert result.ok, result.error
        return result.frame["plant.v"].to_numpy()[1:]
    return run


def cosim_ssp(ssp: Path, algorithm: str):
    from cosim.runner import run_system
    from cosim.system import load_run_system

    def run():
        result = run_system(load_run_system(ssp, algorithm=algorithm))
        assert result.ok, result.error
        return result.frame["plant.v"].to_numpy()[1:]
    return run


def native_yaml(folder: Path) -> Path:
    """paper1_adaptive.yaml with the mpc participant swapped for the native controller FMU."""
    import yaml

    from cosim.export.native_controller import build_native_controller

    fmu = build_native_controller("longitudinal_mpc", folder / "lmpc.fmu")
    data = yaml.safe_load(YAML.read_text())
    parameters = {k: v for k, v in data["participants"]["mpc"]["parameters"].items() if k not in ("ny", "nu")}
    data["participants"]["mpc"] = {"fmu": str(fmu), "parameters": parameters}
    data["participants"]["plant"]["fmu"] = str((YAML.parent / data["participants"]["plant"]["fmu"]).resolve())
    for signal in data["participants"]["road"]["source"].values():
        signal["file"] = str(YAML.parent / signal["file"])
    echoes = {"mpc.v_ref": "mpc.v_ref_out", "mpc.theta": "mpc.theta_out", "mpc.s": "mpc.s_out"}
    data["record"] = [echoes.get(r, r) for r in data["record"]]
    for key in ("metrics", "output"):
        data.pop(key, None)
    path = folder / "paper1_native.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def cosim_native_yaml(path: Path, algorithm: str):
    from cosim.runner import run_system
    from cosim.system import load_run_system

    def run():
        result = run_system(load_run_system(path, algorithm=algorithm))
        assert result.ok, result.error
        return result.frame["plant.v"].to_numpy()[1:]
    return run


def ecos(ssp: Path):
    from cosim.export.external import run_in_ecos

    return lambda: run_in_ecos(ssp, SIGNALS).values["plant.v"]


def libcosim(ssp: Path):
    from cosim.export.external import run_in_libcosim

    return lambda: run_in_libcosim(ssp, SIGNALS).values["plant.v"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()

    import numpy as np

    from cosim.export.ssp import export_ssp
    from cosim.fmubuild import build_all

    build_all()
    folder = Path(tempfile.mkdtemp(prefix="bench-exchange-"))
    ssp = export_ssp(YAML, folder / "paper1.ssp").path
    native = native_yaml(folder)
    native_ssp = export_ssp(native, folder / "paper1_native.ssp").path
    cases = [
        ("cosim", "YAML, Python controller + source, gauss-seidel", cosim_yaml("gauss-seidel")),
        ("cosim", "YAML, Python controller + source, jacobi", cosim_yaml("jacobi")),
        ("cosim", ".ssp, controller FMU + table FMU, gauss-seidel", cosim_ssp(ssp, "gauss-seidel")),
        ("cosim", ".ssp, controller FMU + table FMU, jacobi", cosim_ssp(ssp, "jacobi")),
        ("Ecos", ".ssp, controller FMU + table FMU (Jacobi)", ecos(ssp)),
        ("libcosim", ".ssp, controller FMU + table FMU (Jacobi)", libcosim(ssp)),
        ("cosim", "YAML, native controller FMU + source, jacobi", cosim_native_yaml(native, "jacobi")),
        ("cosim", ".ssp, native controller FMU + table FMU, jacobi", cosim_ssp(native_ssp, "jacobi")),
        ("Ecos", ".ssp, native controller FMU + table FMU (Jacobi)", ecos(native_ssp)),
        ("libcosim", ".ssp, native controller FMU + table FMU (Jacobi)", libcosim(native_ssp)),
    ]
    reference = cosim_yaml("jacobi")()
    rows = []
    for master, what, run in cases:
        run()  # warm-up: imports, first FMU load
        times = []
        for _ in range(args.repeat):
            start = time.perf_counter()
            v = run()
            times.append(time.perf_counter() - start)
        rows.append((master, what, min(times), statistics.median(times), float(np.max(np.abs(v - reference)))))
    print(f"paper-1 closed loop, 1000 steps of 0.1 s, best / median of {args.repeat} runs")
    print()
    print("| master | run | best [s] | median [s] | per step [ms] | max abs dv vs cosim jacobi [m/s] |")
    print("|---|---|---|---|---|---|")
    for master, what, best, median, dv in rows:
        print(f"| {master} | {what} | {best:.3f} | {median:.3f} | {best:.3f} | {dv:.1e} |")


if __name__ == "__main__":
    main()
