"""Flat memory: past the recorder's memory budget the rows live in the result files only, and
everything that needs them (the run's DataFrame, metrics) reads them back, exactly."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from project import SCENARIOS

from cosim import runner
from cosim.observers.recorder import RowsOnDiskError
from cosim.runner import run_system
from cosim.system import load_run_system


@pytest.mark.parametrize("formats", [("csv",), ("parquet",), ("csv", "parquet")])
def test_rows_past_the_budget_are_read_back_from_the_files(built_fmus, tmp_path, monkeypatch, formats):
    path = SCENARIOS / "paper1_fixed.yaml"  # 1001 rows x 18 columns, and metrics
    in_memory = run_system(load_run_system(path), tmp_path / "memory", formats=formats)
    monkeypatch.setattr(runner, "MEMORY_BUDGET", 20_000)  # bytes: a few chunks of 500 rows
    spilled = run_system(load_run_system(path), tmp_path / "disk", formats=formats)
    assert in_memory.ok and spilled.ok
    recorder_frame = in_memory.frame
    disk_frame = spilled.frame
    assert list(disk_frame.columns) == list(recorder_frame.columns)
    exact = [c for c in recorder_frame.columns if not c.endswith("solve_time")]
    pd.testing.assert_frame_equal(disk_frame[exact], recorder_frame[exact], check_exact=True)
    keys = set(in_memory.metrics)
    assert keys == set(spilled.metrics) and keys
    for key in keys:  # metrics of the rows read back equal those of the rows in memory
        a, b = in_memory.metrics[key], spilled.metrics[key]
        if isinstance(a, float) and "time" not in key:
            assert a == b or (np.isnan(a) and np.isnan(b)), key
    meta = json.loads((tmp_path / "disk" / "run.json").read_text())
    assert meta["rows_recorded"] == 1001


def test_a_spilled_recorder_says_where_the_rows_are(built_fmus, tmp_path, monkeypatch):
    from cosim.master.execution import Execution
    from cosim.observers import CsvSink, Recorder

    system = load_run_system(SCENARIOS / "demo_pi_speed.yaml")
    algorithm = system.algorithm({"plant": ["v"]})
    recorder = Recorder(algorithm, ["plant.v"], chunk_rows=100)
    recorder.sinks = [CsvSink(tmp_path / "results.csv", recorder.columns)]
    recorder.memory_budget = 1000
    Execution(algorithm, system.spec.time.start, system.spec.time.stop, [recorder]).run()
    assert recorder.spilled and recorder.rows == 601
    with pytest.raises(RowsOnDiskError, match="601 rows outgrew the recorder's memory budget of 1000 bytes"):
        recorder.frame()
    assert len(pd.read_csv(tmp_path / "results.csv")) == 601
