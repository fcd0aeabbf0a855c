"""Sweep throughput: runs per second of a 200-run validation suite, 1 and 2 local workers and a
Dask LocalCluster, and where a run's time goes (FMU loading vs stepping), with and without
reusing loaded FMUs across runs in a worker. All measured in one invocation.

The suite is the demo run (``scenarios/demo_pi_speed.yaml``: VehicleLongitudinal FMU, PI
controller, 60 s at 0.1 s) over 20 masses x 10 controller gains = 200 runs, with two criteria.
Each configuration runs into a fresh folder (no --resume), so every run is executed.

A second table times ``cosim validate scenarios/validate_longitudinal.yaml`` (60 paper-1 runs)
as a user runs it, the whole process from the command line (imports, checking, runs, reports),
with 1 and 2 local workers and a Dask LocalCluster of 2: the median of ``--repeat`` runs,
the configurations interleaved.

Run: ``python bench/sweep.py [--runs 200] [--repeat 3]``
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def write_suite(folder: Path, runs: int) -> Path:
    masses = max(1, runs // 10)
    path = folder / "sweep.yaml"
    path.write_text(f"""\
name: sweep
base: {ROOT / 'scenarios' / 'demo_pi_speed.yaml'}
matrix:
  mass: {{parameter: plant.m, range: {{start: 1200, stop: 1800, num: {masses}}}}}
  kp: {{parameter: ctrl.kp, range: {{start: 0.4, stop: 1.3, num: 10}}}}
criteria:
  - {{name: tracking, expr: "max(abs(plant.v - road.v_ref)) < 8", after: 10}}
  - {{name: bounded, expr: "max(abs(ctrl.u)) <= 3"}}
""")
    return path


def load_share(out: Path) -> tuple[float, float, int, int]:
    init = step = 0.0
    loaded = reused = 0
    for run in (out / "runs").glob("*/run.json"):
        meta = json.loads(run.read_text())["metadata"]
        init += meta.get("initialize_time_s", 0.0)
        step += meta.get("step_time_s", 0.0)
        pool = meta.get("fmu_pool", {})
        loaded, reused = max(loaded, pool.get("loaded", 0)), max(reused, pool.get("reused", 0))
    return init, step, loaded, reused


def cli_wall(folder: Path, options: list[str]) -> float:
    """Wall time [s] of ``cosim validate validate_longitudinal.yaml`` in a fresh process."""
    out = folder / f"cli-{time.monotonic_ns()}"
    command = [sys.executable, "-m", "cosim.cli", "validate", str(ROOT / "scenarios" / "validate_longitudinal.yaml"),
               "--out", str(out), "-q", *options]
    start = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True, cwd=ROOT)
    elapsed = time.perf_counter() - start
    if done.returncode not in (0, 1):  # 1: a criterion failed, which is the suite's verdict
        raise RuntimeError(done.stderr)
    return elapsed


def validate_longitudinal_table(folder: Path, repeat: int) -> None:
    configs = [("1 local worker", ["--workers", "1"]), ("2 local workers", ["--workers", "2"]),
               ("Dask LocalCluster, 2 workers", ["--dask", "local", "--workers", "2"])]
    times: dict[str, list[float]] = {name: [] for name, _ in configs}
    for _ in range(repeat):
        for name, options in configs:
            times[name].append(cli_wall(folder, options))
    medians = {name: statistics.median(values) for name, values in times.items()}
    base = medians["1 local worker"]
    local2 = medians["2 local workers"]
    print(f"\ncosim validate scenarios/validate_longitudinal.yaml (60 runs), process wall time, median of {repeat}\n")
    print("| configuration | wall time [s] | all times [s] | speed-up vs 1 worker | vs 2 local workers |")
    print("|---|---:|---|---:|---:|")
    for name, median in medians.items():
        print(f"| {name} | {median:.2f} | {', '.join(f'{t:.2f}' for t in times[name])} | {base / median:.2f} | "
              f"{median / local2:.2f} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--runs", type=int, default=200)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    from cosim.fmubuild import build_all
    from cosim.validate import run_suite

    build_all()
    folder = Path(tempfile.mkdtemp(prefix="cosim-sweep-"))
    suite = write_suite(folder, args.runs)
    configs = [
        ("1 worker", dict(workers=1), "1"),
        ("2 workers", dict(workers=2), "1"),
        ("2 workers, no FMU reuse", dict(workers=2), "0"),
        ("Dask LocalCluster, 2 workers", dict(workers=2, dask="local"), "1"),
    ]
    rows = []
    for name, kwargs, reuse in configs:
        os.environ["COSIM_FMU_REUSE"] = reuse
        out = folder / name.replace(" ", "_").replace(",", "")
        start = time.perf_counter()
        result = run_suite(suite, out, **kwargs)
        elapsed = time.perf_counter() - start
        init, step, _, _ = load_share(out)
        n = len(result.suite.runs)
        rows.append((name, n, elapsed, n / elapsed, init / (init + step)))
    os.environ.pop("COSIM_FMU_REUSE", None)
    base = rows[0][3]
    print(f"\n{rows[0][1]}-run suite (demo_pi_speed, 600 steps per run), {os.cpu_count()} CPUs\n")
    print("| configuration | runs | wall time [s] | runs / s | speed-up vs 1 worker | FMU loading share of run time |")
    print("|---|---:|---:|---:|---:|---:|")
    for name, n, elapsed, rate, share in rows:
        print(f"| {name} | {n} | {elapsed:.1f} | {rate:.2f} | {rate / base:.2f} | {share * 100:.1f} % |")
    print("\nFMU loading share = sum of each run's setup + initialisation time (unzip, dlopen, instantiate,"
          "\nor reset of a reused instance) over its setup + stepping time, from run.json.")
    validate_longitudinal_table(folder, args.repeat)


if __name__ == "__main__":
    main()
