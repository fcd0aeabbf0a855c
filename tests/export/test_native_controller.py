"""The native longitudinal MPC FMU (C + OSQP's generated solver) against the Python controller.

Equivalence is checked under Jacobi, where a controller participant and a controller FMU both
apply u_k from t_{k+1} (under Gauss-Seidel the participant applies it from t_k, an FMU without
feedthrough cannot). Measured (paper1_adaptive / paper1_fixed, 1000 samples): u within 9e-10 /
2.3e-12 of the Python controller at every step, the same OSQP iteration count at every step.
The FMU is then run where cosim cannot be imported: fmpy, libcosim and Ecos in a child process
whose ``cosim`` and ``controllers`` imports are blocked, and the C host (natively, under wine and
under qemu-aarch64) with no Python at all.
"""

from __future__ import annotations

import json
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from interop_reference import after_each_step
from lxml import etree
from project import ROOT, SCENARIOS, require_module, require_program

from cosim.cli import main
from cosim.export.native_controller import NativeExportError, build_native_controller
from cosim.report.metrics import longitudinal_metrics
from cosim.runner import run_system
from cosim.scenario import parse_run_text
from cosim.system import build_system

ECHOES = {"mpc.v_ref": "mpc.v_ref_out", "mpc.theta": "mpc.theta_out", "mpc.s": "mpc.s_out"}
U_TOLERANCE = 1e-4  # OSQP's tolerances are 1e-5: the issue's bound; measured <= 9e-10


@pytest.fixture(scope="session")
def native_mpc(tmp_path_factory):
    folder = tmp_path_factory.mktemp("native")
    return {version: build_native_controller("longitudinal_mpc", folder / f"lmpc{version}.fmu", fmi_version=version)
            for version in (2, 3)}


def _absolute(data: dict) -> dict:
    for participant in data["participants"].values():
        if "fmu" in participant and not Path(participant["fmu"]).is_absolute():
            participant["fmu"] = str((SCENARIOS / participant["fmu"]).resolve())
        for signal in (participant.get("source") or {}).values():
            if "file" in signal:
                signal["file"] = str(SCENARIOS / signal["file"])
    data.pop("output", None)
    return data


def python_run_file(name: str, algorithm: str = "jacobi", stop: float | None = None,
                    extra: dict | None = None) -> str:
    data = _absolute(yaml.safe_load((SCENARIOS / name).read_text()))
    data["algorithm"] = algorithm
    data["participants"]["mpc"].setdefault("parameters", {}).update(extra or {})
    if stop is not None:
        data["time"]["stop"] = stop
    return yaml.safe_dump(data)


def native_run_file(name: str, fmu: Path, algorithm: str = "jacobi", stop: float | None = None,
                    extra: dict | None = None) -> str:
    """The scenario with the controller participant swapped for the native FMU (one line of a run
    file, plus the echo outputs' FMU names and the fixed weights as W_1..W_4)."""
    data = _absolute(yaml.safe_load((SCENARIOS / name).read_text()))
    data["algorithm"] = algorithm
    if stop is not None:
        data["time"]["stop"] = stop
    parameters = {k: v for k, v in data["participants"]["mpc"].get("parameters", {}).items() if k not in ("ny", "nu")}
    for i, w in enumerate(parameters.pop("W", [])):
        parameters[f"W_{i + 1}"] = w
    parameters.update(extra or {})
    data["participants"]["mpc"] = {"fmu": str(fmu), "parameters": parameters}
    data["record"] = [ECHOES.get(r, r) for r in data["record"]]
    data.pop("metrics", None)  # computed below on the renamed columns
    return yaml.safe_dump(data)


def _run(text: str, name: str):
    result = run_system(build_system(parse_run_text(text, SCENARIOS / name)))
    assert result.ok, result.error
    return result.frame


def _metrics(frame: pd.DataFrame) -> dict:
    frame = frame.rename(columns={v: k for k, v in ECHOES.items()})
    values = longitudinal_metrics(frame, None, {})
    return {k: v for k, v in values.items() if not k.startswith("solve_time")}


@pytest.mark.parametrize("scenario", ["paper1_adaptive.yaml", "paper1_fixed.yaml"])
def test_the_native_fmu_gives_the_python_controllers_results(native_mpc, scenario):
    reference = _run(python_run_file(scenario), scenario)
    native = _run(native_run_file(scenario, native_mpc[2]), scenario)
    assert len(native) == len(reference) == 1001
    u_error = np.abs(native["mpc.u"].to_numpy() - reference["mpc.u"].to_numpy())
    assert u_error.max() <= U_TOLERANCE, float(u_error.max())
    assert (native["mpc.iterations"] == reference["mpc.iterations"]).all()  # the same ADMM path
    for name in ("W1", "W2", "W3", "W4", "status", "fallback"):
        np.testing.assert_array_equal(native[f"mpc.{name}"], reference[f"mpc.{name}"], err_msg=name)
    theirs, ours = _metrics(native), _metrics(reference)
    for key, value in ours.items():
        assert abs(theirs[key] - value) <= 1e-3 * max(abs(value), 1e-9), (key, theirs[key], value)
    assert ours["rms_speed_error"] > 0.1 and ours["samples"] == 1000  # a real run, not a flat line


def test_the_fmi3_fmu_gives_the_same_results(native_mpc):
    scenario = "paper1_adaptive.yaml"
    fmi2 = _run(native_run_file(scenario, native_mpc[2], stop=30.0), scenario)
    fmi3 = _run(native_run_file(scenario, native_mpc[3], stop=30.0), scenario)
    for column in ("mpc.u", "mpc.J", "plant.v", "mpc.iterations"):
        np.testing.assert_array_equal(fmi3[column], fmi2[column], err_msg=column)


def test_the_fmu_declares_what_it_is(native_mpc):
    from fmpy.validation import validate_fmu

    for version, fmu in native_mpc.items():
        assert validate_fmu(str(fmu)) == [], version
        with zipfile.ZipFile(fmu) as archive:
            root = etree.fromstring(archive.read("modelDescription.xml"))
            names = archive.namelist()
        cs = root.find("CoSimulation")
        state = "canGetAndSetFMUstate" if version == 2 else "canGetAndSetFMUState"
        assert cs.get("canBeInstantiatedOnlyOncePerProcess") == "true" and cs.get(state) == "false"
        assert "Fixed at export: ny = 20, nu = 5" in root.get("description")
        assert any(n.endswith("lmpc_workspace.c") for n in names) and "sources/model.c" in names
        assert "documentation/licenses/OSQP-LICENSE.txt" in names  # Apache-2.0 code inside
        licence = zipfile.ZipFile(fmu).read("documentation/licenses/OSQP-LICENSE.txt").decode()
        assert "Apache License" in licence
        ours = zipfile.ZipFile(fmu).read("documentation/licenses/LICENSE.txt").decode()
        assert ours == (ROOT / "LICENSE").read_text() and "BSD 2-Clause" in ours
        assert "OSQP-LICENSE.txt" in zipfile.ZipFile(fmu).read("documentation/licenses/README.txt").decode()
        assert root.find("VendorAnnotations/Tool[@name='cosim']/SampledOutputs" if version == 2 else
                         "Annotations/Annotation[@type='cosim']/SampledOutputs") is not None
    root = etree.fromstring(zipfile.ZipFile(native_mpc[2]).read("modelDescription.xml"))
    variables = {v.get("name"): v for v in root.iter("ScalarVariable")}
    for name, unit in (("m", "kg"), ("sample_period", "s"), ("u_max", "m/s2"), ("v_eps", "m/s")):
        assert variables[name].get("causality") == "parameter" and variables[name][0].get("unit") == unit, name
        assert variables[name].get("description"), name
    assert {"ny", "nu", "cost_form"}.isdisjoint(variables)  # structural: fixed at export, in the description


def test_export_bakes_start_values_and_refuses_what_it_cannot_build(tmp_path, capsys):
    out = tmp_path / "c.fmu"
    assert main(["export-controller", "longitudinal_mpc", str(out), "--set", "ny=12", "--set", "weights=fixed",
                 "--set", "W=[0.4, 0.2, 0.2, 0.2]", "--set", "m=1200"]) == 0
    root = etree.fromstring(zipfile.ZipFile(out).read("modelDescription.xml"))
    starts = {v.get("name"): v[0].get("start") for v in root.iter("ScalarVariable")}
    assert (starts["m"], starts["W_1"], starts["weights"]) == ("1200", "0.4", "2")
    assert "ny = 12" in root.get("description")
    for setting, message in (("cost_form=paper", "not cost_form 'paper'"),
                             ("input_delay_steps=2", "not input_delay_steps = 2"),
                             ("polish=true", "not polish = true")):
        assert main(["export-controller", "longitudinal_mpc", str(tmp_path / "x.fmu"), "--set", setting]) == 1
        assert message in capsys.readouterr().err
    assert main(["export-controller", "pi_speed", str(tmp_path / "x.fmu")]) == 1
    assert "controller 'pi_speed' has no native (C) FMU form yet; export it with --python" in capsys.readouterr().err
    with pytest.raises(NativeExportError, match="pi_speed"):
        build_native_controller("pi_speed", tmp_path / "x.fmu")
    assert not (tmp_path / "x.fmu").exists()


def test_an_out_of_range_parameter_fails_initialisation_naming_it(native_mpc):
    """The FMU's own checks, in an importer that does not read min/max first (fmpy), and in cosim,
    which refuses a start value outside min/max before the run."""
    from fmpy import simulate_fmu
    from fmpy.fmi1 import FMICallException

    from cosim.errors import ConfigError

    for start, message in (({"Ks": 2.0}, "parameter Ks = 2 is out of range: must be <= 1"),
                           ({"u_initial": 5.0}, "parameter u_initial (5) must lie in [u_min, u_max] = [-4, 3]"),
                           ({"du_min": 0.1}, "parameters du_min (0.1) and du_max (0.25) must satisfy du_min <= 0")):
        logged = []
        with pytest.raises(FMICallException, match="fmi2ExitInitializationMode failed"):
            simulate_fmu(str(native_mpc[2]), start_values=start, stop_time=1.0, output_interval=0.1,
                         debug_logging=True, logger=lambda env, name, status, category, text: logged.append(text))
        assert any(f"fmi2ExitInitializationMode: {message}".encode() in text for text in logged), (start, logged)
    scenario = "paper1_adaptive.yaml"
    with pytest.raises(ConfigError, match=r"'Ks' = 2.0 is above its maximum 1.0"):
        build_system(parse_run_text(native_run_file(scenario, native_mpc[2], stop=1.0, extra={"Ks": 2.0}),
                                    SCENARIOS / scenario))
    result = run_system(build_system(parse_run_text(
        native_run_file(scenario, native_mpc[2], stop=1.0, extra={"u_initial": 5.0}), SCENARIOS / scenario)))
    assert not result.ok and "parameter u_initial (5) must lie in [u_min, u_max]" in str(result.error)


def test_a_failing_qp_is_held_reported_and_then_stops_the_run_with_the_status(native_mpc, caplog):
    """max_iter = 10 (fewer than OSQP needs here: 12 on average): the Python controller and the FMU both hold the
    shifted plan on the same samples (fallback = 1, status 7 = maximum iterations) and stop
    after the same number; the FMU says why in its log and in the run's error."""
    scenario = "paper1_adaptive.yaml"
    reference = run_system(build_system(parse_run_text(
        python_run_file(scenario, stop=20.0, extra={"max_iter": 10}),
        SCENARIOS / scenario)))
    native = run_system(build_system(parse_run_text(
        native_run_file(scenario, native_mpc[2], stop=20.0, extra={"max_iter": 10}), SCENARIOS / scenario)))
    assert reference.frame["mpc.fallback"].sum() > 0  # the case happens
    rows = min(len(reference.frame), len(native.frame))
    np.testing.assert_array_equal(native.frame["mpc.fallback"][:rows], reference.frame["mpc.fallback"][:rows])
    np.testing.assert_array_equal(native.frame["mpc.status"][:rows], reference.frame["mpc.status"][:rows])
    assert not reference.ok and not native.ok  # both stop at the same sample: 5 held plans, then the error
    assert len(native.frame) == len(reference.frame)
    assert "QP failed (OSQP status 7) 6 times in a row (max_consecutive_fallbacks = 5)" in str(native.error)
    assert "maximum iterations" in str(reference.error)
    warnings = [r.getMessage() for r in caplog.records if r.name == "cosim.participants.fmu.mpc"]
    assert any("QP failed (OSQP status 7): holding the shifted previous plan (1 in a row)" in w for w in warnings)


# -- where cosim is not ------------------------------------------------------------------------

_BLOCK = "import sys\nsys.modules['cosim'] = None\nsys.modules['controllers'] = None\n"

_LIBCOSIM = _BLOCK + """
import json
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
from libcosimpy.CosimObserver import CosimObserver
log_output_level(CosimLogLevel.ERROR)
ssp, steps, out = sys.argv[1], int(sys.argv[2]), sys.argv[3]
execution = CosimExecution.from_ssp_file(ssp)
observer = CosimObserver.create_last_value()
execution.add_observer(observer=observer)
index = {n: execution.slave_index_from_instance_name(n) for n in ("mpc", "plant")}
refs = {n: {v.name.decode(): v.reference for v in execution.slave_variables(i)} for n, i in index.items()}
values = {"mpc.u": [], "plant.v": []}
for _ in range(steps):
    assert execution.step()
    values["mpc.u"].append(observer.last_real_values(slave_index=index["mpc"], variable_references=[refs["mpc"]["u"]])[0])
    values["plant.v"].append(observer.last_real_values(slave_index=index["plant"], variable_references=[refs["plant"]["v"]])[0])
json.dump(values, open(out, "w"))
"""

_ECOS = _BLOCK + """
import json
from ecospy import EcosLib, EcosSimulation
EcosLib.set_log_level("err")
ssp, steps, out = sys.argv[1], int(sys.argv[2]), sys.argv[3]
values = {"mpc.u": [], "plant.v": []}
with EcosSimulation(step_size=0.1, ssp_path=ssp) as sim:
    assert sim.init(start_time=0.0, parameter_set="default")
    for _ in range(steps):
        sim.step()
        values["mpc.u"].append(sim.get_real("mpc::u"))
        values["plant.v"].append(sim.get_real("plant::v"))
    sim.terminate()
json.dump(values, open(out, "w"))
"""

_FMPY = _BLOCK + """
import json
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
plant_path, mpc_path, steps, out = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4]
def load(path, name):
    md = read_model_description(path)
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(path), modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName=name)
    return fmu, {v.name: v.valueReference for v in md.modelVariables}
plant, pv = load(plant_path, "plant")
mpc, mv = load(mpc_path, "mpc")
for fmu in (plant, mpc):
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0, stopTime=steps * 0.1)
plant.setReal([pv["v0"], pv["theta"], pv["s"]], [20.0, 0.05, 0.3])
mpc.setReal([mv["v_ref"], mv["theta"], mv["s"]], [25.0, 0.05, 0.3])
for fmu in (plant, mpc):
    fmu.enterInitializationMode()
for _ in range(2):  # cosim's initialisation rounds
    mpc.setReal([mv["v"]], plant.getReal([pv["v"]]))
    plant.setReal([pv["u"]], mpc.getReal([mv["u"]]))
for fmu in (plant, mpc):
    fmu.exitInitializationMode()
values = {"mpc.u": [], "plant.v": []}
for k in range(steps):  # Jacobi: outputs at t_k to the inputs, then both step
    v, u = plant.getReal([pv["v"]]), mpc.getReal([mv["u"]])
    mpc.setReal([mv["v"]], v)
    plant.setReal([pv["u"]], u)
    t, h = k / 10, (k + 1) / 10 - k / 10
    mpc.doStep(t, h)
    plant.doStep(t, h)
    values["mpc.u"].append(mpc.getReal([mv["u"]])[0])
    values["plant.v"].append(plant.getReal([pv["v"]])[0])
json.dump(values, open(out, "w"))
"""

CONSTANT_ROAD = """\
time: {{start: 0.0, stop: {stop}, step: 0.1}}
algorithm: jacobi
participants:
  plant: {{fmu: "{plant}", parameters: {{v0: 20.0, theta: 0.05, s: 0.3}}}}
  mpc: {mpc}
connections:
  - {{from: plant.v, to: mpc.v}}
  - {{from: mpc.u, to: plant.u}}
record: [plant.v, mpc.u]
"""


def _constant_road(mpc: str, stop: float = 20.0) -> str:
    return CONSTANT_ROAD.format(stop=stop, plant=ROOT / "fmus/build/VehicleLongitudinal.fmu", mpc=mpc)


def _python_constant_road():
    text = _constant_road("{controller: longitudinal_mpc, parameters: {weights: adaptive}}")
    text = text.replace("connections:", "  road: {source: {v_ref: {profile: constant, value: 25.0, unit: m/s}, "
                                        "theta: {profile: constant, value: 0.05, unit: rad}, "
                                        "s: {profile: constant, value: 0.3, unit: '1'}}}\nconnections:")
    text += ("  \nconnections_extra: []\n" if False else "")
    data = yaml.safe_load(text)
    data["connections"] += [{"from": "road.v_ref", "to": "mpc.v_ref"}, {"from": "road.theta", "to": "mpc.theta"},
                            {"from": "road.s", "to": "mpc.s"}]
    return _run(yaml.safe_dump(data), "constant.yaml")


def _child(script: str, *args: str, tmp_path: Path) -> dict:
    path, out = tmp_path / "child.py", tmp_path / "child.json"
    path.write_text(script)
    done = subprocess.run([sys.executable, str(path), *args, str(out)], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(out.read_text())


def _compare(values: dict, reference: pd.DataFrame, shift: int = 0) -> None:
    for signal in ("mpc.u", "plant.v"):
        theirs = np.asarray(values[signal])
        ours = after_each_step(reference, signal, {"mpc"})  # the others read after each step
        assert len(theirs) == len(ours)
        error = np.abs(theirs - ours)
        assert error.max() <= U_TOLERANCE, (signal, float(error.max()))


def test_fmpy_runs_the_fmu_in_a_process_without_cosim(native_mpc, tmp_path):
    reference = _python_constant_road()
    values = _child(_FMPY, str(ROOT / "fmus/build/VehicleLongitudinal.fmu"), str(native_mpc[2]), "200",
                    tmp_path=tmp_path)
    _compare(values, reference)
    assert np.ptp(reference["plant.v"]) > 1.0  # it accelerates from 20 to 25 m/s


@pytest.mark.parametrize("importer", ["libcosim", "ecos"])
def test_libcosim_and_ecos_run_the_fmu_in_a_process_without_cosim(native_mpc, tmp_path, importer):
    require_module("libcosimpy" if importer == "libcosim" else "ecospy", f"the {importer} check")
    from cosim.export.ssp import export_ssp

    scenario = "paper1_adaptive.yaml"
    run_file = tmp_path / "native.yaml"
    run_file.write_text(native_run_file(scenario, native_mpc[2], stop=30.0))
    ssp = export_ssp(run_file, tmp_path / "native.ssp").path
    reference = _run(python_run_file(scenario, stop=30.0), scenario)
    values = _child(_LIBCOSIM if importer == "libcosim" else _ECOS, str(ssp), "300", tmp_path=tmp_path)
    _compare(values, reference)


@pytest.fixture(scope="session")
def cross_built(tmp_path_factory):
    require_module("ziglang", "cross-compiling the controller")
    from cosim.fmubuild import build_all

    folder = tmp_path_factory.mktemp("native-cross")
    mpc = build_native_controller("longitudinal_mpc", folder / "lmpc.fmu", platforms="all")
    plant = next(r.path for r in build_all(["VehicleLongitudinal"], build_dir=folder, platforms="all")
                 if r.fmi_version == 2)
    return folder, mpc, plant


def test_the_cross_built_controller_passes_the_binary_checks(cross_built):
    from cosim.fmubuild.binaries import check_fmu_binaries, fmu_binaries

    _, mpc, _ = cross_built
    assert set(fmu_binaries(mpc)) == {"linux64", "aarch64-linux", "win64", "darwin64"}
    assert check_fmu_binaries(mpc) == []


@pytest.mark.parametrize("platform, emulator, package", [
    ("native", None, None),
    ("aarch64-linux", "qemu-aarch64", "qemu-user libc6:arm64"),
    ("x86_64-windows", "wine", "wine"),
])
def test_the_c_host_runs_the_controller_and_plant_without_python(cross_built, platform, emulator, package):
    from cosim.export.host_run import run_in_host

    if emulator:
        require_program(emulator, package)
    folder, mpc, plant = cross_built
    text = CONSTANT_ROAD.format(stop=20.0, plant=plant, mpc=f'{{fmu: "{mpc}", parameters: '
                                                            f'{{v_ref: 25.0, theta: 0.05, s: 0.3}}}}')
    reference = _python_constant_road()
    result = run_in_host(build_system(parse_run_text(text, "host.yaml")), platform, build_dir=folder)
    assert len(result) == len(reference) == 201
    for signal in ("mpc.u", "plant.v"):
        error = np.abs(result[signal].to_numpy() - reference[signal].to_numpy())
        assert error.max() <= U_TOLERANCE, (platform, signal, float(error.max()))


def test_the_cross_built_controller_gives_the_native_builds_numbers(cross_built):
    """The Windows and aarch64 Linux builds under wine and qemu against the native Linux build,
    all in the C host (measured: bit for bit; allowed 1e-12)."""
    from cosim.export.host_run import run_in_host

    require_program("wine", "wine")
    require_program("qemu-aarch64", "qemu-user libc6:arm64")
    folder, mpc, plant = cross_built
    text = CONSTANT_ROAD.format(stop=20.0, plant=plant, mpc=f'{{fmu: "{mpc}", parameters: '
                                                            f'{{v_ref: 25.0, theta: 0.05, s: 0.3}}}}')
    runs = {p: run_in_host(build_system(parse_run_text(text, "host.yaml")), p, build_dir=folder)
            for p in ("native", "aarch64-linux", "x86_64-windows")}
    for platform in ("aarch64-linux", "x86_64-windows"):
        for signal in ("mpc.u", "plant.v"):
            error = np.abs(runs[platform][signal].to_numpy() - runs["native"][signal].to_numpy())
            assert error.max() <= 1e-12, (platform, signal, float(error.max()))


def test_export_ssp_with_native_controllers_for_every_platform(cross_built, tmp_path):
    """`cosim export-ssp --native-controllers --platforms all`: the controller participant becomes a
    native FMU with its parameters baked in, cosim's plant is rebuilt for all five platforms, and
    the archive runs in libcosim and back in cosim as the Python controller does."""
    require_module("libcosimpy", "the libcosim run of the archive")
    from cosim.export.external import run_in_libcosim
    from cosim.fmubuild.binaries import fmu_binaries
    from cosim.system import load_run_system

    scenario = SCENARIOS / "paper1_adaptive.yaml"
    out = tmp_path / "paper1_native.ssp"
    assert main(["export-ssp", str(scenario), str(out), "--native-controllers", "--platforms", "all"]) == 0
    with zipfile.ZipFile(out) as archive:
        archive.extractall(tmp_path / "unpacked")
    resources = tmp_path / "unpacked" / "resources"
    assert set(fmu_binaries(resources / "VehicleLongitudinal.fmu")) == {"linux64", "aarch64-linux", "win64", "darwin64"}
    assert set(fmu_binaries(resources / "mpc.fmu")) == {"linux64", "aarch64-linux", "win64", "darwin64"}
    md = etree.fromstring(zipfile.ZipFile(resources / "mpc.fmu").read("modelDescription.xml"))
    assert md.get("generationTool").startswith("cosim.fmubuild") and not (resources / "mpc.ssv").exists()
    reference = _run(python_run_file("paper1_adaptive.yaml"), "paper1_adaptive.yaml")
    libcosim = run_in_libcosim(out, ["mpc.u", "plant.v"])
    _compare(libcosim.values, reference)
    again = run_system(load_run_system(out, algorithm="jacobi"))
    assert again.ok, again.error
    assert np.abs(again.frame["mpc.u"].to_numpy() - reference["mpc.u"].to_numpy()).max() <= U_TOLERANCE
