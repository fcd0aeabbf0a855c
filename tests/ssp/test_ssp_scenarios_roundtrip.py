"""Every example run file of scenarios/ goes to SSP and back with the same results (controllers as
controller FMUs, sources as table FMUs): what the export promises a user of another tool."""

from __future__ import annotations

import numpy as np
import pytest
from project import SCENARIOS

from cosim.export.ssp import export_ssp
from cosim.runner import run_system
from cosim.system import load_run_system

RUN_FILES = sorted(p.name for p in SCENARIOS.glob("*.yaml")
                   if not any(line.startswith(("matrix:", "runs:", "criteria:")) for line in p.read_text().splitlines()))
TIMING = ("solve_time",)  # wall-clock measurements differ from run to run


@pytest.mark.parametrize("name", RUN_FILES)
def test_every_example_run_file_round_trips_through_ssp(built_fmus, tmp_path, name):
    report = export_ssp(SCENARIOS / name, tmp_path / f"{name}.ssp")
    original = run_system(load_run_system(SCENARIOS / name))
    again = run_system(load_run_system(report.path))
    assert original.ok and again.ok, (original.error, again.error)
    # a controller output named like one of its inputs is renamed in the FMU (report.signal_map)
    compared = {c: report.signal_map.get(c, c) for c in original.frame.columns if not c.endswith(TIMING)}
    assert all(target in again.frame.columns for target in compared.values()), compared
    for column, target in compared.items():
        assert np.array_equal(again.frame[target].to_numpy(), original.frame[column].to_numpy()), column
