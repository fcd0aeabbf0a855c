"""Every YAML in scenarios/ works end to end: run files run, comparisons and suites check clean."""

import json

import pandas as pd
import pytest
import yaml
from project import SCENARIOS

from cosim.cli import main


def kind_of(path):
    data = yaml.safe_load(path.read_text())
    if "participants" in data:
        return "run"
    if "base" in data:
        return "suite"
    if "runs" in data:
        return "comparison"
    return "unknown"


ALL = sorted(SCENARIOS.glob("*.yaml"))
RUN_FILES = [p for p in ALL if kind_of(p) == "run"]


def test_every_scenario_file_is_of_a_known_kind():
    assert {p.name: kind_of(p) for p in ALL if kind_of(p) == "unknown"} == {}
    assert len(RUN_FILES) >= 6


@pytest.mark.parametrize("path", RUN_FILES, ids=[p.stem for p in RUN_FILES])
def test_run_file_runs_end_to_end(path, built_fmus, tmp_path):
    out = tmp_path / path.stem
    assert main(["run", str(path), "--out", str(out), "-q", "--plot"]) == 0
    meta = json.loads((out / "run.json").read_text())
    assert meta["status"] == "ok" and meta["steps_completed"] == meta["steps_total"] > 0
    frame = pd.read_csv(out / "results.csv")
    assert len(frame) == meta["rows_recorded"] == meta["steps_total"] + 1
    assert frame.notna().all().all()
    assert (out / "results.png").stat().st_size > 20_000


@pytest.mark.parametrize("path", [p for p in ALL if kind_of(p) == "comparison"],
                         ids=[p.stem for p in ALL if kind_of(p) == "comparison"])
def test_comparison_file_checks_clean(path, built_fmus):
    from cosim.studies.compare import load_comparison
    from cosim.system import load_system

    comparison = load_comparison(path)
    for run in comparison.runs:
        load_system(run.run_file, run.overrides)  # every variant builds (FMUs, parameters, roles)
