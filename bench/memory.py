"""Peak memory against run length: does a run's memory stay flat however many steps it takes?

Runs ``cosim run`` in a fresh process for each length (``/usr/bin/time -f %M``: the peak resident
set size, RSS) on an FMU-only chain (the zoo's ``ZooVanDerPol.x0 -> ZooFeedthrough.u1``, FMI 2.0,
step 1 ms, recording x0, x1 and y1), once with Parquet results and once with CSV, in both the
compiled and the Python stepping loop. Reported: peak RSS [MB], its ratio to the shortest run's,
the wall time and the rows written.

Run: ``python bench/memory.py [--steps 10000,1000000,10000000] [--loops compiled,python]``
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

STEP = 0.001


def _run_file(folder: Path, steps: int) -> Path:
    from cosim.fmubuild import build_all

    paths = {r.path.stem: r.path for r in build_all(["ZooVanDerPol", "ZooFeedthrough"])}
    path = folder / f"chain-{steps}.yaml"
    path.write_text(f"""\
time: {{stop: {steps * STEP:.3f}, step: {STEP}}}
participants:
  osc: {{fmu: "{paths['ZooVanDerPol']}"}}
  ft: {{fmu: "{paths['ZooFeedthrough']}", parameters: {{k: 1.0, c: 0.0}}}}
connections:
  - {{from: osc.x0, to: ft.u1}}
record: [osc.x0, osc.x1, ft.y1]
""")
    return path


def measure(run_file: Path, out: Path, fmt: str, loop: str) -> tuple[float, float]:
    """(peak RSS [MB], wall time [s]) of ``cosim run`` in a fresh process."""
    command = ["/usr/bin/time", "-f", "%M", sys.executable, "-m", "cosim.cli", "run", str(run_file),
               "--out", str(out), "--format", fmt, "-q"]
    started = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True, env={**os.environ, "COSIM_LOOP": loop})
    wall = time.perf_counter() - started
    if done.returncode != 0:
        raise RuntimeError(done.stderr)
    peak_kb = int(done.stderr.strip().splitlines()[-1])
    return peak_kb / 1024, wall


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--steps", default="10000,1000000,10000000")
    parser.add_argument("--loops", default="compiled,python")
    parser.add_argument("--formats", default="parquet,csv")
    args = parser.parse_args()
    lengths = [int(s) for s in args.steps.split(",")]
    folder = Path(tempfile.mkdtemp(prefix="bench-memory-"))
    print("| loop | format | steps | peak RSS [MB] | ratio to the shortest | wall [s] |")
    print("|---|---|---:|---:|---:|---:|")
    for loop in args.loops.split(","):
        for fmt in args.formats.split(","):
            base = None
            for steps in lengths:
                peak, wall = measure(_run_file(folder, steps), folder / f"out-{loop}-{fmt}-{steps}", fmt, loop)
                base = base or peak
                print(f"| {loop} | {fmt} | {steps:,} | {peak:.1f} | {peak / base:.3f} | {wall:.1f} |", flush=True)


if __name__ == "__main__":
    main()
