"""Controllers as FMUs (``cosim export-controller``) and sources as table FMUs.

The controller FMU runs the same Python code as the controller participant, so in the same
closed loop (same plant FMU, same ordering) every output must be equal to the last bit; the
tests compare with exact equality. The FMU is run by fmpy through cosim's FMU participant, as
any importer would, not called as Python.
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path

import numpy as np
import pytest
from project import ROOT, SCENARIOS

import controllers
from cosim.cli import main
from cosim.export.controller_fmu import build_controller_fmu, controller_interface
from cosim.export.table_fmu import build_table_fmu
from cosim.participants.fmu_archive import read_fmu_info
from cosim.participants.sources import Profile
from cosim.runner import run_system
from cosim.scenario import load_run, parse_run_text
from cosim.system import build_system

# Outputs that are not a function of the inputs: OSQP's measured solve time.
TIMING = ("solve_time",)


@pytest.fixture(scope="module")
def mpc_fmu(tmp_path_factory) -> Path:
    return build_controller_fmu("longitudinal_mpc", tmp_path_factory.mktemp("ctrl") / "longitudinal_mpc.fmu")


def test_controller_fmu_passes_fmpy_validate(mpc_fmu):
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(mpc_fmu)) == []
    # ... and the command-line validator says so too.
    result = subprocess.run([sys.executable, "-m", "fmpy.cli", "validate", str(mpc_fmu)],
                            capture_output=True, text=True, check=False)
    assert result.returncode == 0 and "No problems found" in result.stdout, result.stdout + result.stderr


def test_controller_fmu_has_the_participants_interface(mpc_fmu):
    info = read_fmu_info(mpc_fmu)
    controller = controllers.create("longitudinal_mpc")
    inputs = {n: v for n, v in info.variables.items() if v.causality == "input"}
    outputs = {n: v for n, v in info.variables.items() if v.causality == "output"}
    params = {n: v for n, v in info.variables.items() if v.causality == "parameter"}
    assert [(s.name, s.unit, s.start) for s in controller.inputs] == [
        (n, v.unit, v.start) for n, v in inputs.items()]
    input_names = {s.name for s in controller.inputs}
    expected = [(s.name + ("_out" if s.name in input_names else ""), s.unit) for s in controller.outputs]
    assert expected == [(n, v.unit) for n, v in outputs.items()]
    assert all(v.type == "Real" and v.depends_on is None for v in outputs.values())  # feedthrough
    config = controllers.spec("longitudinal_mpc").config_cls()
    fields = {f for f in config.__dataclass_fields__}
    assert set(params) == fields
    assert params["ny"].type == "Integer" and params["ny"].start == config.ny  # typed start values
    assert params["sample_period"].type == "Real" and params["sample_period"].start == config.sample_period
    assert params["polish"].type == "Boolean"
    assert params["weights"].type == "String" and params["weights"].start == "adaptive"
    assert json.loads(params["W"].start) == list(config.W)  # a tuple: JSON in a String
    assert json.loads(params["max_consecutive_fallbacks"].start) is None
    assert "REQUIRES a Python" in info.description and "cosim" in info.description


def test_export_controller_cli_bakes_start_values_and_reports_bad_input(tmp_path, capsys):
    out = tmp_path / "c.fmu"
    assert main(["export-controller", "longitudinal_mpc", str(out), "--python", "--set", "ny=25",
                 "--set", "weights=fixed"]) == 0
    info = read_fmu_info(out)
    assert info.variables["ny"].start == 25 and info.variables["weights"].start == "fixed"
    assert main(["export-controller", "longitudinl_mpc", str(tmp_path / "x.fmu")]) == 1
    assert "did you mean 'longitudinal_mpc'" in capsys.readouterr().err
    assert main(["export-controller", "longitudinal_mpc", str(tmp_path / "x.fmu"), "--set", "ny=abc"]) == 1
    assert "parameter 'ny' must be an integer" in capsys.readouterr().err
    assert main(["export-controller", "longitudinal_mpc", str(tmp_path / "x.fmu"), "--set", "nope=1"]) == 1
    assert "unknown parameter 'nope'" in capsys.readouterr().err
    assert not (tmp_path / "x.fmu").exists()


def _paper1_with(controller_block: str, algorithm: str = "gauss-seidel", stop: float = 100.0) -> str:
    return textwrap.dedent(f"""\
        time: {{start: 0.0, stop: {stop}, step: 0.1}}
        algorithm: {algorithm}
        participants:
          plant: {{fmu: "{ROOT / 'fmus/build/VehicleLongitudinal.fmu'}", parameters: {{v0: 20.0}}}}
          mpc: {controller_block}
          road:
            source:
              theta: {{profile: csv, file: "{SCENARIOS / 'paper1_road.csv'}", column: theta_deg, unit: deg}}
              s: {{profile: csv, file: "{SCENARIOS / 'paper1_road.csv'}", column: s, interpolation: step, unit: "1"}}
              v_ref: {{profile: csv, file: "{SCENARIOS / 'paper1_road.csv'}", column: v_ref, interpolation: step, unit: m/s}}
        connections:
          - {{from: plant.v, to: mpc.v}}
          - {{from: road.v_ref, to: mpc.v_ref}}
          - {{from: road.theta, to: mpc.theta, convert: auto}}
          - {{from: road.s, to: mpc.s}}
          - {{from: mpc.u, to: plant.u}}
          - {{from: road.theta, to: plant.theta, convert: auto}}
          - {{from: road.s, to: plant.s}}
        """)


def _run(text: str):
    result = run_system(build_system(parse_run_text(text, "loop.yaml")))
    assert result.ok, result.error
    return result.frame


def _assert_same_outputs(participant_frame, fmu_frame, input_names=("v", "v_ref", "theta", "s")):
    compared = 0
    for column in participant_frame.columns:
        if column == "time" or column.split(".")[-1] in TIMING:
            continue
        participant, _, variable = column.partition(".")
        fmu_column = f"{participant}.{variable}_out" if participant == "mpc" and variable in input_names else column
        np.testing.assert_array_equal(fmu_frame[fmu_column].to_numpy(), participant_frame[column].to_numpy(),
                                      err_msg=column)
        compared += 1
    assert compared >= 15


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_controller_fmu_closed_loop_equals_the_controller_participant(built_fmus, mpc_fmu, algorithm):
    params = "{weights: adaptive, sample_period: 0.1, ny: 20, nu: 5}"
    native = _run(_paper1_with(f"{{controller: longitudinal_mpc, parameters: {params}}}", algorithm))
    packaged = _run(_paper1_with(f'{{fmu: "{mpc_fmu}", parameters: {params}}}', algorithm))
    _assert_same_outputs(native, packaged)
    assert np.ptp(native["plant.v"]) > 1.0 and np.abs(native["mpc.u"]).max() > 0.1  # a real run


def test_controller_fmu_json_and_literal_parameters_and_held_samples(built_fmus, mpc_fmu):
    # Fixed weights (a tuple parameter: JSON in the FMU) and a sample period of 2 T_s: the FMU
    # holds its outputs between samples as cosim's decimated participant does.
    native = _run(_paper1_with("{controller: longitudinal_mpc, parameters: {weights: fixed, "
                               "W: [0.5, 0.2, 0.0, 0.3], sample_period: 0.2}}", stop=30.0))
    packaged = _run(_paper1_with(f'{{fmu: "{mpc_fmu}", parameters: {{weights: fixed, '
                                 f'W: "[0.5, 0.2, 0.0, 0.3]", sample_period: 0.2}}}}', stop=30.0))
    _assert_same_outputs(native, packaged)
    u = packaged["mpc.u"].to_numpy()
    assert np.all(u[0:-1:2] == u[1::2])  # held over two communication steps: rows t_2k and t_2k+1
    assert np.all(packaged["mpc.W1"].to_numpy()[1:] == 0.5)


def test_controller_fmu_bad_parameter_fails_the_run_with_the_reason(built_fmus, mpc_fmu):
    text = _paper1_with(f'{{fmu: "{mpc_fmu}", parameters: {{W: "[0.5, 0.2"}}}}', stop=1.0)
    result = run_system(build_system(parse_run_text(text, "bad.yaml")))
    assert not result.ok
    assert "parameter 'W' must be JSON" in str(result.error)
    text = _paper1_with(f'{{fmu: "{mpc_fmu}", parameters: {{nu: 50}}}}', stop=1.0)
    result = run_system(build_system(parse_run_text(text, "bad.yaml")))
    assert not result.ok and "nu must be in [1, ny=20], got 50" in str(result.error)


BLOCK_COSIM = textwrap.dedent("""\
    import importlib.abc, sys
    class Block(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path, target=None):
            if name == "controllers" or name.startswith("controllers."):
                raise ModuleNotFoundError(f"No module named {name!r}", name=name)
    sys.meta_path.insert(0, Block())
    import fmpy
    messages = []
    try:
        fmpy.simulate_fmu(sys.argv[1], stop_time=0.3, step_size=0.1, fmi_type="CoSimulation",
                          debug_logging=True, logger=lambda *a: messages.append(a[4].decode()))
        print("RAN")
    except Exception as exc:
        print("FAILED", exc)
    print("\\n".join(messages))
    """)


def test_controller_fmu_without_cosim_fails_at_instantiation_with_a_clear_message(mpc_fmu, tmp_path):
    script = tmp_path / "no_cosim.py"
    script.write_text(BLOCK_COSIM)
    result = subprocess.run([sys.executable, str(script), str(mpc_fmu)], capture_output=True, text=True,
                            timeout=120, check=False)
    out = result.stdout
    assert "FAILED Failed to instantiate model" in out, out + result.stderr
    assert "needs a Python >= 3.11 with cosim" in out and "importing 'controllers' failed" in out, out
    assert "pip install cosim-fmu (not 'cosim', an unrelated project on PyPI)" in out, out


def test_controller_fmu_rejects_a_step_longer_than_its_sample_period(built_fmus, mpc_fmu):
    text = _paper1_with(f'{{fmu: "{mpc_fmu}", parameters: {{sample_period: 0.05}}}}', stop=1.0)
    result = run_system(build_system(parse_run_text(text, "bad.yaml")))
    assert not result.ok and "longer than the controller's sample_period" in str(result.error)


# -- table FMUs ------------------------------------------------------------------------------


def test_table_fmu_reproduces_the_source_participant_bit_for_bit(built_fmus, tmp_path):
    system = build_system(load_run(SCENARIOS / "paper1_adaptive.yaml"))
    source = system.participants["road"]
    fmu = build_table_fmu(source, tmp_path / "road.fmu")
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(fmu)) == []
    info = read_fmu_info(fmu)
    assert {n: v.unit for n, v in info.variables.items()} == {"theta": "deg", "s": "1", "v_ref": "m/s"}
    # Source participant vs table FMU, each alone in a run (outputs recorded after every step).
    native = _run(textwrap.dedent(f"""\
        time: {{stop: 100.0, step: 0.1}}
        participants:
          road:
            source:
              theta: {{profile: csv, file: "{SCENARIOS / 'paper1_road.csv'}", column: theta_deg, unit: deg}}
              s: {{profile: csv, file: "{SCENARIOS / 'paper1_road.csv'}", column: s, interpolation: step, unit: "1"}}
              v_ref: {{profile: csv, file: "{SCENARIOS / 'paper1_road.csv'}", column: v_ref, interpolation: step, unit: m/s}}
        """))
    table = _run(f'time: {{stop: 100.0, step: 0.1}}\nparticipants:\n  road: {{fmu: "{fmu}"}}\n')
    for column in ("road.theta", "road.s", "road.v_ref"):
        np.testing.assert_array_equal(table[column].to_numpy(), native[column].to_numpy(), err_msg=column)
    assert np.ptp(native["road.theta"]) > 5  # the road really has grades


def test_table_fmu_arithmetic_equals_profile_on_and_between_breakpoints():
    import importlib.util

    path = ROOT / "cosim" / "export" / "pythonfmu_slaves" / "table_slave.py"
    spec = importlib.util.spec_from_file_location("table_slave_under_test", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    rng = np.random.default_rng(7)
    times = np.cumsum(rng.uniform(0.05, 3.0, 40))
    values = rng.normal(size=40)
    points = np.concatenate([times, times - 1e-9, times + 1e-9, rng.uniform(-1, times[-1] + 1, 2000)])
    for interpolation in ("linear", "step"):
        profile = Profile(times, values, interpolation)
        table = module._Table(times.tolist(), values.tolist(), interpolation)
        assert [table(t) for t in points.tolist()] == [profile(t) for t in points.tolist()]


def test_table_fmu_snaps_time_to_nanoseconds():
    # Ecos accumulates t += h in double; the table must still switch at the breakpoint.
    import importlib.util

    path = ROOT / "cosim" / "export" / "pythonfmu_slaves" / "table_slave.py"
    spec = importlib.util.spec_from_file_location("table_slave_under_test2", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    t = 0.0
    for _ in range(99):
        t += 0.1  # Ecos' communication point of step 99: 9.899999999999984, not 9.9
    assert t != 9.9 and t + 0.1 < 10.0
    assert module._seconds(t) + module._seconds(0.1) == 10.0  # = cosim's 9.9 + 0.1


def test_fmus_do_not_carry_cosim_code(mpc_fmu):
    with zipfile.ZipFile(mpc_fmu) as archive:
        names = archive.namelist()
    assert "resources/controller.json" in names and "resources/cosim_controller_longitudinal_mpc.py" in names
    assert not any(n.startswith(("resources/controllers/", "resources/cosim/")) for n in names)
    assert controller_interface("longitudinal_mpc").output_map()["v_ref"] == "v_ref_out"


def test_two_different_controller_fmus_in_one_process(mpc_fmu, tmp_path):
    # pythonfmu imports each FMU's slave module by name: the modules must not collide.
    import fmpy
    from fmpy.fmi2 import FMU2Slave

    lateral = build_controller_fmu("lateral_mpc", tmp_path / "lateral_mpc.fmu")
    slaves = []
    for index, fmu in enumerate((mpc_fmu, lateral)):
        md = fmpy.read_model_description(str(fmu))
        unzipped = fmpy.extract(str(fmu), unzipdir=str(tmp_path / f"u{index}"))
        slave = FMU2Slave(guid=md.guid, unzipDirectory=unzipped,
                          modelIdentifier=md.coSimulation.modelIdentifier, instanceName=f"c{index}")
        slave.instantiate()
        slave.setupExperiment(startTime=0.0)
        slave.enterInitializationMode()
        slave.exitInitializationMode()
        slave.doStep(0.0, 0.1)
        slaves.append((md, slave))
    names = [md.modelName for md, _ in slaves]
    assert names == ["LongitudinalMpcController", "LateralMpcController"]
    for md, slave in slaves:
        vr = {v.name: v.valueReference for v in md.modelVariables}
        key = "u" if "u" in vr else "delta_cmd"
        assert np.isfinite(slave.getReal([vr[key]])[0])
        slave.terminate()
        slave.freeInstance()


# -- review: xs:double literals, the sampling grid ---------------------------------------------


@pytest.fixture(scope="module")
def pi_fmu(tmp_path_factory) -> Path:
    return build_controller_fmu("pi_speed", tmp_path_factory.mktemp("pi") / "pi_speed.fmu")


def _slave_module(name: str):
    import importlib.util

    path = ROOT / "cosim" / "export" / "pythonfmu_slaves" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(f"{name}_xs_under_test", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_non_finite_start_values_are_written_as_xs_double(tmp_path):
    from fmpy.validation import validate_fmu
    from lxml import etree

    from cosim.documents.xsd import xs_double
    from cosim.fmubuild.modeldescription import number

    values = [0.1, -0.0, 1e300, 5e-324, float("inf"), float("-inf"), float("nan")]
    assert [xs_double(v) for v in values] == ["0.1", "-0.0", "1e+300", "5e-324", "INF", "-INF", "NaN"]
    for name in ("controller_slave", "table_slave"):  # their own copies (they run without cosim)
        assert [_slave_module(name).xs_double(v) for v in values] == [xs_double(v) for v in values]
    assert [number(v) for v in (2.0, float("inf"), float("-inf"))] == ["2", "INF", "-INF"]

    out = tmp_path / "pi.fmu"
    assert main(["export-controller", "pi_speed", str(out), "--python", "--set", "u_min=-.inf"]) == 0
    assert validate_fmu(str(out)) == []
    with zipfile.ZipFile(out) as archive:
        root = etree.fromstring(archive.read("modelDescription.xml"))
    u_min = root.find("ModelVariables/ScalarVariable[@name='u_min']/Real")
    assert u_min.get("start") == "-INF"
    assert read_fmu_info(out).variables["u_min"].start == -np.inf


def test_controller_fmu_refuses_a_step_that_does_not_divide_its_sample_period(built_fmus, pi_fmu):
    from fmpy.fmi1 import FMICallException
    from fmu_driver import Plant

    text = textwrap.dedent(f"""\
        time: {{stop: 0.4, step: 0.04}}
        participants:
          plant: {{fmu: "{built_fmus['VehicleLongitudinal']}"}}
          ctrl: {{fmu: "{pi_fmu}"}}
        connections:
          - {{from: plant.v, to: ctrl.v}}
          - {{from: ctrl.u, to: plant.u}}
        """)
    result = run_system(build_system(parse_run_text(text, "offgrid.yaml")))
    assert not result.ok
    assert "communication step 0.04 s does not divide the controller's sample_period 0.1 s" in str(result.error)
    with Plant(pi_fmu) as ctrl:
        ctrl.initialize()
        with pytest.raises(FMICallException):
            ctrl.do_step(0.0, 0.03)
        assert "does not divide the controller's sample_period" in ctrl.text()


def test_controller_fmu_samples_on_the_grid_of_its_start_time(pi_fmu):
    from fmu_driver import Plant

    # sample_period 0.1 from startTime 1.0: samples at 1.1, 1.2, 1.3 even when the first step
    # comes at 1.05 (it samples then: the instant 1.0 has passed), never at 1.15 or 1.25.
    with Plant(pi_fmu) as ctrl:
        ctrl.initialize(start_time=1.0, v=0.0, v_ref=1.0, theta=0.0)
        u = []
        for k in range(6):
            ctrl.do_step(1.05 + 0.05 * k, 0.05)
            u.append(ctrl.get("u")[0])
    # u = kp e + I with e = 1: 0.8, then I grows by ki Ts e = 0.015 at each sample
    np.testing.assert_allclose(u, [0.8, 0.815, 0.815, 0.83, 0.83, 0.845], rtol=0, atol=1e-12)


def test_export_controller_reports_a_parameter_the_controller_cannot_take(tmp_path, capsys):
    out = tmp_path / "x.fmu"
    assert main(["export-controller", "longitudinal_mpc", str(out),
                 "--set", "input_delay_steps=100000000000000000000"]) == 1
    err = capsys.readouterr().err
    assert err.startswith("cosim export-controller: error: controller 'longitudinal_mpc': parameter "
                          "'input_delay_steps' must be an integer in [0, 1000], got 100000... (21 digits)")
    assert "Traceback" not in err and not out.exists()
