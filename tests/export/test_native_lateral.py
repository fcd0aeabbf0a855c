"""The native lateral MPC FMU (paper 2 in C, tables per operating speed, OSQP's generated solver)
against the Python controller, on the paper-2 scenarios, under Jacobi (as for the longitudinal MPC:
tests/export/test_native_controller.py). Measured: the commanded angle within 1.2e-9 rad at every
step of every scenario, the same OSQP iteration count at every step."""

from __future__ import annotations

import zipfile

import numpy as np
import pytest
import yaml
from lxml import etree
from project import SCENARIOS, require_program

from cosim.cli import main
from cosim.export.native_controller import NativeExportError, build_native_controller
from cosim.report.metrics import lateral_metrics
from cosim.runner import run_system
from cosim.scenario import parse_run_text
from cosim.system import build_system

DELTA_TOLERANCE = 1e-4  # rad; measured <= 1.2e-9
SCENARIO_RUNS = {  # name: (file, plant and speed source vx or None for the file's own)
    "lane change 1 m/s": ("paper2_lane_change_1ms.yaml", None),
    "lane change 3 m/s": ("paper2_lane_change_3ms.yaml", None),
    "lane change 10 m/s": ("paper2_lane_change_car.yaml", None),
    "lane change 20 m/s": ("paper2_lane_change_car.yaml", 20.0),
    "obstacle 10 m/s": ("paper2_obstacle.yaml", None),
}


def _data(file: str, vx: float | None) -> dict:
    data = yaml.safe_load((SCENARIOS / file).read_text())
    data["record"] = list(dict.fromkeys([*data["record"], "mpc.vx_model", "mpc.clearance_min"]))
    for participant in data["participants"].values():
        if "fmu" in participant:
            participant["fmu"] = str((SCENARIOS / participant["fmu"]).resolve())
    if vx is not None:
        data["participants"]["plant"]["parameters"]["vx"] = vx
        data["participants"]["speed"]["source"]["vx"]["value"] = vx
    data["algorithm"] = "jacobi"
    for key in ("output", "metrics"):
        data.pop(key, None)
    return data


def _system(data: dict, file: str):
    return build_system(parse_run_text(yaml.safe_dump(data), SCENARIOS / file))


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    folder = tmp_path_factory.mktemp("native-lateral")
    out = {}
    for label, (file, vx) in SCENARIO_RUNS.items():
        data = _data(file, vx)
        parameters = data["participants"]["mpc"].get("parameters", {})
        reference_system = _system(data, file)
        reference = run_system(reference_system)
        assert reference.ok, reference.error
        fmu = build_native_controller("lateral_mpc", folder / f"{file}-{vx}.fmu", parameters)
        data["participants"]["mpc"] = {"fmu": str(fmu)}
        native = run_system(_system(data, file))
        assert native.ok, native.error
        out[label] = (reference_system, reference.frame, native.frame, fmu)
    return out


@pytest.mark.parametrize("label", list(SCENARIO_RUNS))
def test_the_native_lateral_fmu_gives_the_python_controllers_results(runs, label):
    system, reference, native, _ = runs[label]
    assert len(native) == len(reference)
    error = np.abs(native["mpc.delta_cmd"].to_numpy() - reference["mpc.delta_cmd"].to_numpy())
    assert error.max() <= DELTA_TOLERANCE, float(error.max())
    assert (native["mpc.iterations"] == reference["mpc.iterations"]).all()
    for name in ("status", "fallback"):
        np.testing.assert_array_equal(native[f"mpc.{name}"], reference[f"mpc.{name}"], err_msg=name)
    ours, theirs = lateral_metrics(reference, system, {}), lateral_metrics(native, system, {})
    for key, value in ours.items():
        if key.startswith("solve_time"):
            continue
        assert abs(theirs[key] - value) <= 1e-3 * max(abs(value), 1e-6), (label, key, theirs[key], value)
    assert np.ptp(reference["plant.Y"]) > 0.5 and np.ptp(reference["mpc.delta_cmd"]) > 0.01  # the car moves over


def test_the_obstacle_run_keeps_its_clearance(runs):
    _, reference, native, _ = runs["obstacle 10 m/s"]
    assert native["mpc.clearance_min"].min() == pytest.approx(reference["mpc.clearance_min"].min(), abs=1e-9)
    assert native["mpc.clearance_min"].min() < 1e5  # the obstacle is there


def test_the_lateral_fmu_states_its_speed_grid_and_parameters(runs):
    from fmpy.validation import validate_fmu

    *_, fmu = runs["lane change 1 m/s"]
    assert validate_fmu(str(fmu)) == []
    root = etree.fromstring(zipfile.ZipFile(fmu).read("modelDescription.xml"))
    description = root.get("description")
    assert "model tables at the operating speeds [1, 2, 3," in description and "N = 20, Nc = 10" in description
    variables = {v.get("name"): v for v in root.iter("ScalarVariable")}
    assert variables["lane_width"][0].get("start") == "1" and variables["delta_max"][0].get("unit") == "rad"
    assert {"N", "Nc", "w_Y", "Cf"}.isdisjoint(variables)  # fixed at export, in the description


def test_a_speed_off_the_grid_uses_the_nearest_model_with_a_warning(tmp_path, caplog):
    file = "paper2_lane_change_car.yaml"
    data = _data(file, 12.5)
    parameters = data["participants"]["mpc"]["parameters"]
    fmu = build_native_controller("lateral_mpc", tmp_path / "grid.fmu", {**parameters, "vx_grid": [10.0, 15.0]})
    data["participants"]["mpc"] = {"fmu": str(fmu)}
    result = run_system(_system(data, file))
    assert result.ok, result.error
    assert set(result.frame["mpc.vx_model"].iloc[1:]) == {10.0}  # the nearest of 12.5 on [1, 10, 15]
    warnings = [r.getMessage() for r in caplog.records if r.name.startswith("cosim.participants.fmu.mpc")]
    assert any("speed 12.5 m/s (operating speed 12.5) is not on the export's speed grid: using the model of 10 m/s"
               in w for w in warnings), warnings
    with pytest.raises(NativeExportError, match=r"vx_grid must be a list of speeds > 0"):
        build_native_controller("lateral_mpc", tmp_path / "bad.fmu", {"vx_grid": [-1.0]})


def test_the_lateral_fmu_runs_in_the_c_host_on_every_platform(tmp_path):
    """The 10 m/s lane change without its sources (the speed as the FMUs' start values): the
    controller, the stepper actuator and the bicycle in the C host, natively, under wine and
    under qemu, against cosim's Jacobi run with the Python controller."""
    from cosim.export.host_run import run_in_host
    from cosim.fmubuild import build_all

    require_program("wine", "wine")
    require_program("qemu-aarch64", "qemu-user libc6:arm64")
    file = "paper2_lane_change_car.yaml"
    data = _data(file, None)
    data["participants"]["mpc"].setdefault("parameters", {})
    reference_data = yaml.safe_load(yaml.safe_dump(data))  # with its constant speed source
    data["participants"].pop("speed")
    data["connections"] = [c for c in data["connections"] if not c["from"].startswith("speed.")]
    reference_data["participants"]["mpc"]["parameters"]["scheduling"] = "fixed"
    reference_data["participants"]["mpc"]["parameters"]["vx_lin"] = 10.0
    reference_run = run_system(_system(reference_data, file))
    assert reference_run.ok, reference_run.error
    reference = reference_run.frame
    plants = {r.path.stem: r.path for r in build_all(["StepperActuator", "BicycleLateral"], build_dir=tmp_path,
                                                     platforms="all") if r.fmi_version == 2}
    fmu = build_native_controller("lateral_mpc", tmp_path / "lat.fmu",
                                  reference_data["participants"]["mpc"]["parameters"], platforms="all")
    data["participants"]["mpc"] = {"fmu": str(fmu), "parameters": {"vx": 10.0}}
    data["participants"]["actuator"]["fmu"] = str(plants["StepperActuator"])
    data["participants"]["plant"]["fmu"] = str(plants["BicycleLateral"])
    data["record"] = [r for r in data["record"] if r in ("mpc.delta_cmd", "plant.Y", "actuator.delta")]
    system = _system(data, file)
    for platform in ("native", "aarch64-linux", "x86_64-windows"):
        result = run_in_host(system, platform, build_dir=tmp_path)
        error = np.abs(result["mpc.delta_cmd"].to_numpy() - reference["mpc.delta_cmd"].to_numpy())
        assert error.max() <= DELTA_TOLERANCE, (platform, float(error.max()))
        assert abs(result["plant.Y"].iloc[-1] - reference["plant.Y"].iloc[-1]) <= 1e-6, platform


def test_the_cli_exports_the_lateral_mpc_natively(tmp_path):
    out = tmp_path / "lat.fmu"
    assert main(["export-controller", "lateral_mpc", str(out), "--set", "parameter_set=small_car",
                 "--set", "vx_grid=[1, 3]"]) == 0
    root = etree.fromstring(zipfile.ZipFile(out).read("modelDescription.xml"))
    assert "operating speeds [1, 3] m/s" in root.get("description")
    assert main(["export-controller", "lateral_mpc", str(tmp_path / "x.fmu"), "--set", "polish=true"]) == 1
