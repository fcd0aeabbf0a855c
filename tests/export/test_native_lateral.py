"""The native lateral MPC FMU (paper 2 in C, tables per operating speed, OSQP's generated solver)
against the Python controller, on the paper-2 scenarios, under Jacobi (as for the longitudinal MPC:
tests/export/test_native_controller.py). Measured: the commanded angle within 1.2e-9 rad at every
step of every scenario, the same OSQP iteration count at every step."""

from __future__ import annotations

import zipfile

import numpy as np
import pytest
import yaml
from interop_reference import after_each_step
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


def test_the_adaptive_mpc_is_refused_with_the_reason(tmp_path, capsys):
    assert main(["export-controller", "lateral_mpc", str(tmp_path / "x.fmu"), "--set", "adaptation=stiffness"]) == 1
    err = capsys.readouterr().err
    assert "cannot do adaptation = stiffness" in err and "export with adaptation: none" in err
    assert not (tmp_path / "x.fmu").exists()


_SSP_RUN = """import sys
sys.modules['cosim'] = None
sys.modules['controllers'] = None
import json
ssp, importer, steps, out = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4]
values = {"mpc.delta_cmd": [], "plant.Y": []}
if importer == "libcosim":
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    log_output_level(CosimLogLevel.ERROR)
    execution = CosimExecution.from_ssp_file(ssp)
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer=observer)
    where = {}
    for signal in values:
        name, variable = signal.split(".")
        index = execution.slave_index_from_instance_name(name)
        where[signal] = (index, {v.name.decode(): v.reference for v in execution.slave_variables(index)}[variable])
    for _ in range(steps):
        assert execution.step()
        for signal, (index, ref) in where.items():
            values[signal].append(observer.last_real_values(slave_index=index, variable_references=[ref])[0])
else:
    from ecospy import EcosLib, EcosSimulation
    EcosLib.set_log_level("err")
    with EcosSimulation(step_size=0.01, ssp_path=ssp) as sim:
        assert sim.init(start_time=0.0, parameter_set="default")
        for _ in range(steps):
            sim.step()
            for signal in values:
                values[signal].append(sim.get_real(signal.replace(".", "::")))
        sim.terminate()
json.dump(values, open(out, "w"))
"""


@pytest.mark.parametrize("importer", ["libcosim", "ecos"])
def test_libcosim_and_ecos_run_the_lateral_fmu_in_a_process_without_cosim(runs, tmp_path, importer):
    """The 10 m/s lane change as an SSP with the native controller FMU, in libcosim and Ecos in a
    child process whose cosim and controllers imports are blocked."""
    import json
    import subprocess
    import sys

    from project import require_module

    from cosim.export.ssp import export_ssp

    require_module("libcosimpy" if importer == "libcosim" else "ecospy", f"the {importer} check")
    _, reference, _, fmu = runs["lane change 10 m/s"]
    data = _data("paper2_lane_change_car.yaml", None)
    data["participants"]["mpc"] = {"fmu": str(fmu)}
    run_file = tmp_path / "lateral.yaml"
    run_file.write_text(yaml.safe_dump(data))
    ssp = export_ssp(run_file, tmp_path / "lateral.ssp").path
    script, out = tmp_path / "child.py", tmp_path / "child.json"
    script.write_text(_SSP_RUN)
    steps = len(reference) - 1
    done = subprocess.run([sys.executable, str(script), str(ssp), importer, str(steps), str(out)],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    values = json.loads(out.read_text())
    for signal, tolerance in (("mpc.delta_cmd", DELTA_TOLERANCE), ("plant.Y", 1e-4)):
        error = np.abs(np.asarray(values[signal]) - after_each_step(reference, signal, {"mpc"}))
        assert error.max() <= tolerance, (importer, signal, float(error.max()))


def test_a_bad_parameter_fails_initialisation_naming_it(runs):
    from fmpy import simulate_fmu
    from fmpy.fmi1 import FMICallException

    *_, fmu = runs["lane change 1 m/s"]
    for start, message in (({"delta_initial": 0.5}, "parameter |delta_initial| (0.5) must be <= delta_max (0.35)"),
                           ({"target_lane": 0}, "the lane change needs target_lane != start_lane"),
                           ({"start_lane": 3}, "lanes: start_lane (3), target_lane (1) and obstacle_lane (0) must be "
                                               "below lanes (2)")):
        logged = []
        with pytest.raises(FMICallException, match="fmi2ExitInitializationMode failed"):
            simulate_fmu(str(fmu), start_values=start, stop_time=0.2, output_interval=0.1, debug_logging=True,
                         logger=lambda env, name, status, category, text: logged.append(text))
        assert any(message.encode() in text for text in logged), (start, logged)


_FMPY_JACOBI = """import sys
sys.modules['cosim'] = None
sys.modules['controllers'] = None
import json
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
plan = json.load(open(sys.argv[1]))
fmus, refs = {}, {}
for name, path in plan["fmus"].items():
    md = read_model_description(path)
    fmus[name] = FMU2Slave(guid=md.guid, unzipDirectory=extract(path), modelIdentifier=md.coSimulation.modelIdentifier,
                           instanceName=name)
    refs[name] = {v.name: v.valueReference for v in md.modelVariables}
    refs[name + "/type"] = {v.name: v.type for v in md.modelVariables}
    fmus[name].instantiate()
    fmus[name].setupExperiment(startTime=0.0)
for name, values in plan["starts"].items():
    for key, value in values.items():
        kind = refs[name + "/type"][key]
        setter = fmus[name].setInteger if kind in ("Integer", "Enumeration") else (
            fmus[name].setBoolean if kind == "Boolean" else fmus[name].setReal)
        setter([refs[name][key]], [int(value) if kind != "Real" else value])
for fmu in fmus.values():
    fmu.enterInitializationMode()
def transfer():
    got = [fmus[a].getReal([refs[a][x]])[0] for a, x, b, y in plan["connections"]]
    for (a, x, b, y), value in zip(plan["connections"], got):
        fmus[b].setReal([refs[b][y]], [value])
for _ in fmus:
    transfer()
for fmu in fmus.values():
    fmu.exitInitializationMode()
record = {f"{n}.{v}": [] for n, v in plan["record"]}
step_ns = plan["step_ns"]
for k in range(plan["steps"]):
    transfer()
    t = k * step_ns / 1e9
    h = (k + 1) * step_ns / 1e9 - t
    for fmu in fmus.values():
        fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)
    for n, v in plan["record"]:
        record[f"{n}.{v}"].append(fmus[n].getReal([refs[n][v]])[0])
json.dump(record, open(sys.argv[2], "w"))
"""


def test_fmpy_runs_the_lateral_fmu_in_a_process_without_cosim(tmp_path):
    """The 10 m/s lane change: the native controller, the stepper actuator and the bicycle FMU
    stepped by a plain fmpy Jacobi loop in a child process without cosim, against cosim's Jacobi run
    with the Python controller (its speed from a constant source; the FMUs get it as a start value)."""
    import json
    import subprocess
    import sys

    file = "paper2_lane_change_car.yaml"
    data = _data(file, None)
    reference = run_system(_system(data, file))
    assert reference.ok, reference.error
    fmu = build_native_controller("lateral_mpc", tmp_path / "lat.fmu", data["participants"]["mpc"]["parameters"])
    connections = [c for c in data["connections"] if not c["from"].startswith("speed.")]
    assert all("scale" not in c and "offset" not in c for c in connections)
    plan = {
        "fmus": {"mpc": str(fmu), "actuator": data["participants"]["actuator"]["fmu"],
                 "plant": data["participants"]["plant"]["fmu"]},
        "starts": {"mpc": {"vx": 10.0}, "plant": dict(data["participants"]["plant"].get("parameters", {})),
                   "actuator": dict(data["participants"]["actuator"].get("parameters", {}))},
        "connections": [[*c["from"].split("."), *c["to"].split(".")] for c in connections],
        "steps": len(reference.frame) - 1, "step_ns": 10_000_000,
        "record": [["mpc", "delta_cmd"], ["plant", "Y"]],
    }
    (tmp_path / "plan.json").write_text(json.dumps(plan))
    script, out = tmp_path / "child.py", tmp_path / "out.json"
    script.write_text(_FMPY_JACOBI)
    done = subprocess.run([sys.executable, str(script), str(tmp_path / "plan.json"), str(out)],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    values = json.loads(out.read_text())
    for signal, tolerance in (("mpc.delta_cmd", DELTA_TOLERANCE), ("plant.Y", 1e-4)):
        error = np.abs(np.asarray(values[signal]) - after_each_step(reference.frame, signal, {"mpc"}))
        assert error.max() <= tolerance, (signal, float(error.max()))
