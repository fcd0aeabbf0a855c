"""Fast start: a command imports only what it needs (issue 15). Measured with /usr/bin/time here:
`cosim run scenarios/demo_pi_speed.yaml` 0.59 s -> 0.30 s, a paper-1 run 1.4 s -> 0.75 s, once
pandas (the results frame, built on first access) and scipy.signal (imported where a ZOH or a
filter is computed, not by the default fused paper-1 path) left the start-up path."""

from __future__ import annotations

import json
import subprocess
import sys

from project import ROOT, SCENARIOS

PROBE = """import json, sys
from cosim.cli import main
code = main(["run", sys.argv[1], "--out", sys.argv[2], "-q"])
print(json.dumps({"code": code, "modules": sorted(m for m in ("pandas", "scipy.signal", "matplotlib", "pyarrow")
                                                  if m in sys.modules)}))
"""


def _modules_after_run(run_file, out):
    done = subprocess.run([sys.executable, "-c", PROBE, str(run_file), str(out)], capture_output=True, text=True,
                          timeout=300, cwd=ROOT)
    assert done.returncode == 0, done.stderr[-2000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_a_run_without_metrics_imports_neither_pandas_nor_scipy_signal(built_fmus, tmp_path):
    result = _modules_after_run(SCENARIOS / "demo_pi_speed.yaml", tmp_path / "demo")
    assert result == {"code": 0, "modules": []}
    assert (tmp_path / "demo" / "results.csv").stat().st_size > 1000  # the results are written all the same


def test_the_default_paper1_run_does_not_import_scipy_signal(built_fmus, tmp_path):
    result = _modules_after_run(SCENARIOS / "paper1_adaptive.yaml", tmp_path / "p1")
    assert result["code"] == 0 and "scipy.signal" not in result["modules"]
    assert json.loads((tmp_path / "p1" / "metrics.json").read_text())["samples"] == 1000


def test_metrics_are_computed_without_pandas(built_fmus, tmp_path):
    """The built-in metrics read the recorder's columns as numpy arrays: the paper-2 lane change
    (metrics: lateral, no CSV input) imports no pandas (1.28 s -> 1.05 s, 196 -> 123 MB here)."""
    result = _modules_after_run(SCENARIOS / "paper2_lane_change_car.yaml", tmp_path / "lc")
    assert result["code"] == 0 and {"pandas", "pyarrow", "matplotlib"}.isdisjoint(result["modules"])
    # (scipy.signal is imported here: the lateral MPC computes its ZOH model at the run's speed)
    metrics = json.loads((tmp_path / "lc" / "metrics.json").read_text())
    assert metrics["samples"] > 100 and metrics["final_lateral_error"] < 0.01
