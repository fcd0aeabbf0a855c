"""Rows mean "the values at this time" (docs/orchestrator.md, "Recording"): the row at t_k holds
the plant's outputs at t_k and the command a sampled controller computed at t_k from them."""

import numpy as np
import pandas as pd
import pytest
from project import SCENARIOS
from ssp_tools import rewrite

import controllers
from cosim.runner import run_system
from cosim.system import load_system


@pytest.fixture(scope="module")
def demo(built_fmus, tmp_path_factory):
    out = tmp_path_factory.mktemp("rows")
    runs = {}
    for chunk_rows in (500, 7):  # one chunk, and chunks whose borders fall between a row and its command
        system = load_system(SCENARIOS / "demo_pi_speed.yaml")  # records plant.v, ctrl.u, road.v_ref, road.theta
        result = run_system(system, out / str(chunk_rows), formats=("csv", "parquet"), chunk_rows=chunk_rows)
        assert result.ok, result.error
        runs[chunk_rows] = result
    return system, runs, out


def test_each_row_holds_the_command_computed_from_its_own_measurements(demo):
    """Replaying the PI controller on the measurements of each row gives that row's command, from
    the first row on; the last row (the stop time, nothing decided) repeats the last command."""
    system, runs, _ = demo
    frame = runs[500].frame
    replay = controllers.create("pi_speed", {"kp": 0.8, "ki": 0.15, "u_min": -4.0, "u_max": 3.0})
    replay.reset()
    commands = []
    for t, v, v_ref, theta in frame[["time", "plant.v", "road.v_ref", "road.theta"]].to_numpy()[:-1]:
        commands.append(replay.step(t, {"v": v, "v_ref": v_ref, "theta": theta})["u"])
    np.testing.assert_array_equal(frame["ctrl.u"].to_numpy()[:-1], commands)
    # the reference steps from 15 to 22 m/s at 5 s: the row of 5 s holds the controller's reaction
    at = {round(t, 6): i for i, t in enumerate(frame["time"])}
    assert frame["road.v_ref"].iloc[at[5.0]] == 22.0 and frame["road.v_ref"].iloc[at[4.9]] == 15.0
    assert frame["ctrl.u"].iloc[at[5.0]] > frame["ctrl.u"].iloc[at[4.9]] + 1.0
    assert frame["ctrl.u"].iloc[-1] == frame["ctrl.u"].iloc[-2]


def test_chunk_borders_and_result_files_keep_the_rows(demo):
    _, runs, out = demo
    reference = runs[500].frame
    pd.testing.assert_frame_equal(runs[7].frame, reference)
    for chunk_rows in (500, 7):
        csv = pd.read_csv(out / str(chunk_rows) / "results.csv")
        parquet = pd.read_parquet(out / str(chunk_rows) / "results.parquet")
        for column in reference.columns:
            np.testing.assert_array_equal(csv[column].to_numpy(), reference[column].to_numpy(), err_msg=column)
            np.testing.assert_array_equal(parquet[column].to_numpy(), reference[column].to_numpy(), err_msg=column)
    assert len(reference) == 601


def test_sampled_outputs_are_marked_in_the_fmus_cosim_exports(built_fmus, tmp_path):
    """The controller FMUs cosim writes carry cosim's annotation (the recorder moves their columns);
    the plants do not."""
    from cosim.export.controller_fmu import build_controller_fmu
    from cosim.participants.fmu_archive import read_fmu_info

    packaged = build_controller_fmu("pi_speed", tmp_path / "pi.fmu")
    assert read_fmu_info(packaged).sampled_outputs
    assert not read_fmu_info(built_fmus["VehicleLongitudinal"]).sampled_outputs
    assert not read_fmu_info(built_fmus["VehicleLongitudinal-fmi3"]).sampled_outputs


def _without_annotation(fmu, out):
    """The FMU as a tool other than cosim writes it: no cosim annotation, recorded as FMI says."""
    import zipfile

    text = zipfile.ZipFile(fmu).read("modelDescription.xml").decode()
    start, end = text.index("<VendorAnnotations>"), text.index("</VendorAnnotations>") + len("</VendorAnnotations>")
    return rewrite(fmu, out, replace={"modelDescription.xml": (text[:start] + text[end:]).encode()})


@pytest.mark.parametrize("step, annotated", [(0.1, True), (0.1, False), (0.2, True), (0.2, False)])
def test_metrics_pair_each_command_with_the_measurement_it_was_computed_from(built_fmus, tmp_path, step, annotated):
    """Whether a controller FMU's command is in the row of its sample (cosim's annotation, stepped
    at T_s) or later (no annotation, or stepped every n T_s: FMI's rule), the metrics' sample rows
    pair it with the measurement it was computed from: replaying the controller on the measured
    rows gives the decided rows' commands."""
    from cosim.export.controller_fmu import build_controller_fmu
    from cosim.master.participant import sampled_participants
    from cosim.report.metrics import _samples
    from cosim.scenario import parse_run_text
    from cosim.system import build_system

    parameters = {"kp": 0.8, "ki": 0.15, "u_min": -4.0, "u_max": 3.0, "sample_period": step}
    fmu = build_controller_fmu("pi_speed", tmp_path / "pi.fmu", parameters)
    if not annotated:
        fmu = _without_annotation(fmu, tmp_path / "pi-plain.fmu")
    text = (SCENARIOS / "demo_pi_speed.yaml").read_text()
    block = "    controller: pi_speed\n    parameters: {kp: 0.8, ki: 0.15, u_min: -4.0, u_max: 3.0}\n"
    assert block in text
    text = text.replace(block, f'    fmu: "{fmu}"\n    step: {step}\n')
    system = build_system(parse_run_text(text, SCENARIOS / "demo_pi_speed.yaml"))
    assert ("ctrl" in sampled_participants(system)) == (annotated and step == 0.1)
    result = run_system(system)
    assert result.ok, result.error
    frame = result.frame
    decided, measured = _samples(frame, system, "ctrl", 0.0)
    assert len(decided) == 600 * 0.1 / step
    replay = controllers.create("pi_speed", parameters)
    replay.reset()
    expected = [replay.step(t, {"v": v, "v_ref": r, "theta": th})["u"] for t, v, r, th in
                frame[["time", "plant.v", "road.v_ref", "road.theta"]].to_numpy()[measured]]
    np.testing.assert_allclose(frame["ctrl.u"].to_numpy()[decided], expected, rtol=0, atol=1e-12)
