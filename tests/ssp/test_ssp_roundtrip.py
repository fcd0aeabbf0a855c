"""``cosim export-ssp`` then ``cosim run X.ssp``: the same run as the original YAML.

The exported archive holds the plant FMU, the controller as a controller FMU and the road as a
table FMU; imported back, cosim runs three FMUs where the YAML run had one FMU, a Python
controller and a Python source. The controller and table FMUs compute exactly what the
participants compute (same code, same doubles, same ordering), so the comparison is exact:
every recorded signal equal to the last bit, except OSQP's measured solve time.
"""

from __future__ import annotations

import json
import zipfile

import numpy as np
import pytest
from project import SCENARIOS
from ssp_tools import SSD, find, ns, rewrite

from cosim.cli import main
from cosim.export.ssp import export_ssp
from cosim.runner import run_system
from cosim.scenario import load_run, parse_run_text
from cosim.ssp.schema import SchemaError, schema_problems, validate
from cosim.system import build_system, load_run_system, load_system

TIMING = ("mpc.solve_time",)


@pytest.fixture(scope="module")
def yaml_run(built_fmus):
    result = run_system(load_system(SCENARIOS / "paper1_adaptive.yaml"))
    assert result.ok, result.error
    return result


def _assert_identical(original, imported, signal_map, prefix=""):
    compared = 0
    for column in original.frame.columns:
        if column == "time" or column in TIMING:
            continue
        target = prefix + signal_map[column]
        np.testing.assert_array_equal(imported.frame[target].to_numpy(), original.frame[column].to_numpy(),
                                      err_msg=f"{column} -> {target}")
        compared += 1
    np.testing.assert_array_equal(imported.frame["time"].to_numpy(), original.frame["time"].to_numpy())
    return compared


def test_exported_ssd_and_ssv_validate_against_the_ssp_schema(paper1_ssp, tmp_path):
    with zipfile.ZipFile(paper1_ssp.path) as archive:
        names = set(archive.namelist())
        archive.extractall(tmp_path)
    assert {SSD, "resources/VehicleLongitudinal.fmu", "resources/longitudinal_mpc.fmu", "resources/road.fmu",
            "resources/plant.ssv", "resources/mpc.ssv"} <= names
    assert schema_problems(tmp_path / SSD, "ssd") == []
    for ssv in ("plant.ssv", "mpc.ssv"):
        assert schema_problems(tmp_path / "resources" / ssv, "ssv") == []


def test_the_schema_check_rejects_what_the_standard_forbids(paper1_ssp, tmp_path):
    # A connection without its required endConnector, and an element the schema does not know.
    def edit(root):
        del find(root, "ssd", "Connection", startConnector="u").attrib["endConnector"]
        find(root, "ssd", "System").append(root.makeelement(ns("ssd", "Bogus"), {}))

    broken = rewrite(paper1_ssp.path, tmp_path / "broken.ssp", edit)
    with zipfile.ZipFile(broken) as archive:
        archive.extract(SSD, tmp_path)
    problems = schema_problems(tmp_path / SSD)
    text = "\n".join(map(str, problems))
    assert len(problems) >= 2 and "endConnector" in text and "Bogus" in text
    with pytest.raises(SchemaError, match="does not validate"):
        validate(tmp_path / SSD)


def test_exported_ssd_content(paper1_ssp, tmp_path):
    from lxml import etree

    with zipfile.ZipFile(paper1_ssp.path) as archive:
        root = etree.fromstring(archive.read(SSD))
        mpc_ssv = archive.read("resources/mpc.ssv").decode()
    assert root.get("version") == "1.0"
    experiment = find(root, "ssd", "DefaultExperiment")
    assert float(experiment.get("startTime")) == 0.0 and float(experiment.get("stopTime")) == 100.0
    assert find(root, "osp", "FixedStepAlgorithm").get("baseStepSize") == "0.1"
    assert find(root, "cosim", "Experiment").get("algorithm") == "gauss-seidel"
    theta = find(root, "ssd", "Connection", startElement="road", startConnector="theta", endElement="plant")
    assert theta.get("suppressUnitConversion") == "true"
    transformation = theta.find(ns("ssc", "LinearTransformation"))
    assert float(transformation.get("factor")) == np.pi / 180.0 == 0.017453292519943295
    assert float(transformation.get("offset")) == 0.0
    plain = find(root, "ssd", "Connection", startElement="plant", startConnector="v")
    assert plain.get("suppressUnitConversion") is None and len(plain) == 0
    deg = find(root, "ssc", "Unit", name="deg").find(ns("ssc", "BaseUnit"))
    assert deg.get("rad") == "1" and float(deg.get("factor")) == np.pi / 180.0
    road = find(root, "ssd", "Component", name="road")
    assert road.get("source") == "resources/road.fmu"
    assert [c.get("name") for c in road.iter(ns("ssd", "Connector"))] == ["theta", "s", "v_ref"]
    assert find(road, "ssc", "Real").get("unit") == "deg"
    assert 'name="ny"' in mpc_ssv and '<ssv:Integer value="20"/>' in mpc_ssv
    assert '<ssv:String value="adaptive"/>' in mpc_ssv
    assert paper1_ssp.signal_map["mpc.v_ref"] == "mpc.v_ref_out"


def test_export_then_import_runs_identically_to_the_yaml(paper1_ssp, yaml_run, tmp_path):
    imported = run_system(load_system(paper1_ssp.path), tmp_path / "out")
    assert imported.ok, imported.error
    assert _assert_identical(yaml_run, imported, paper1_ssp.signal_map) >= 15
    assert imported.metadata["step_order"] == yaml_run.metadata["step_order"]
    assert imported.metadata["algorithm"] == "gauss-seidel"
    run = json.loads((tmp_path / "out" / "run.json").read_text())
    assert run["status"] == "ok" and set(run["fmus"]) == {"plant", "mpc", "road"}


def test_export_then_import_identical_under_jacobi_too(paper1_ssp, built_fmus):
    from dataclasses import replace

    original = run_system(build_system(replace(load_run(SCENARIOS / "paper1_adaptive.yaml"), algorithm="jacobi")))
    imported = run_system(load_run_system(paper1_ssp.path, algorithm="jacobi"))
    assert original.ok and imported.ok
    _assert_identical(original, imported, paper1_ssp.signal_map)


def test_cli_export_and_run(built_fmus, tmp_path, capsys):
    ssp = tmp_path / "p1.ssp"
    assert main(["export-ssp", str(SCENARIOS / "paper1_adaptive.yaml"), str(ssp), "--set", "plant.v0=18.0"]) == 0
    assert "3 components" in capsys.readouterr().out
    assert main(["run", str(ssp), "--out", str(tmp_path / "a"), "-q"]) == 0
    assert main(["run", str(ssp), "--out", str(tmp_path / "b"), "-q", "--set", "plant.v0=20.0"]) == 0
    import pandas as pd

    a = pd.read_csv(tmp_path / "a" / "results.csv")
    b = pd.read_csv(tmp_path / "b" / "results.csv")
    assert a["plant.v"].iloc[0] == 18.0 and b["plant.v"].iloc[0] == 20.0  # the SSV and --set
    # A finer communication step than the SSD's: the controller FMU still samples every 0.1 s.
    assert main(["run", str(ssp), "--step", "0.05", "--stop", "10", "--out", str(tmp_path / "c"), "-q"]) == 0
    c = pd.read_csv(tmp_path / "c" / "results.csv")
    assert len(c) == 201 and np.all(c["mpc.u"].to_numpy()[0:-1:2] == c["mpc.u"].to_numpy()[1::2])
    assert main(["run", str(ssp), "--step", "0.2", "--out", str(tmp_path / "d"), "-q"]) == 1
    assert "longer than the controller's sample_period" in capsys.readouterr().err


def test_ssp_participant_group_in_a_run_file(paper1_ssp, yaml_run, tmp_path):
    # The whole exported loop as one 'ssp:' participant: its components become loop_plant, ...
    text = f"""\
time: {{stop: 100.0, step: 0.1}}
participants:
  loop: {{ssp: "{paper1_ssp.path}"}}
"""
    imported = run_system(build_system(parse_run_text(text, tmp_path / "group.yaml")))
    assert imported.ok, imported.error
    assert set(imported.metadata["step_order"]) == {"loop_plant", "loop_mpc", "loop_road"}
    _assert_identical(yaml_run, imported, paper1_ssp.signal_map, prefix="loop_")


def test_ssp_group_connected_to_a_cosim_controller(built_fmus, yaml_run, tmp_path):
    # Export only plant + road, then close the loop in YAML with the Python controller: the
    # imported FMUs and the native participant together reproduce the original run.
    original = (SCENARIOS / "paper1_adaptive.yaml").read_text()
    open_loop = original.split("connections:")[0].replace(
        "  mpc:\n    controller: longitudinal_mpc\n    parameters: {weights: adaptive, sample_period: 0.1, ny: 20, nu: 5}\n",
        "")
    open_loop += ("connections:\n  - {from: road.theta, to: plant.theta, convert: auto}\n"
                  "  - {from: road.s, to: plant.s}\n")
    (tmp_path / "paper1_road.csv").write_bytes((SCENARIOS / "paper1_road.csv").read_bytes())
    run_file = tmp_path / "open_loop.yaml"
    run_file.write_text(open_loop.replace("../fmus/build", str(SCENARIOS.parent / "fmus" / "build")))
    assert main(["export-ssp", str(run_file), str(tmp_path / "open.ssp")]) == 0
    text = f"""\
time: {{stop: 100.0, step: 0.1}}
participants:
  vehicle: {{ssp: "{tmp_path / 'open.ssp'}", prefix: "", parameters: {{plant.v0: 20.0}}}}
  mpc: {{controller: longitudinal_mpc, parameters: {{weights: adaptive, sample_period: 0.1, ny: 20, nu: 5}}}}
connections:
  - {{from: plant.v, to: mpc.v}}
  - {{from: road.v_ref, to: mpc.v_ref}}
  - {{from: road.theta, to: mpc.theta, convert: auto}}
  - {{from: road.s, to: mpc.s}}
  - {{from: mpc.u, to: plant.u}}
record: [plant.v, mpc.u]
"""
    result = run_system(build_system(parse_run_text(text, tmp_path / "closed.yaml")))
    assert result.ok, result.error
    for column in ("plant.v", "mpc.u"):
        np.testing.assert_array_equal(result.frame[column].to_numpy(), yaml_run.frame[column].to_numpy())


def test_ssp_group_parameter_of_an_unknown_component_is_an_error(paper1_ssp, tmp_path):
    from cosim.errors import ConfigError

    text = f"""\
time: {{stop: 1.0, step: 0.1}}
participants:
  loop: {{ssp: "{paper1_ssp.path}", parameters: {{plnt.v0: 3.0}}}}
"""
    with pytest.raises(ConfigError, match=r"plnt.v0: expected component.variable .*did you mean 'plant'"):
        build_system(parse_run_text(text, tmp_path / "g.yaml"))


def test_set_overrides_a_component_parameter_of_an_ssp_group(paper1_ssp, tmp_path):
    import pandas as pd

    run_file = tmp_path / "group.yaml"
    run_file.write_text(f'time: {{stop: 2.0, step: 0.1}}\nparticipants:\n  loop: {{ssp: "{paper1_ssp.path}"}}\n'
                        f'record: [loop_plant.v]\n')
    assert main(["run", str(run_file), "--out", str(tmp_path / "o"), "-q", "--set", "loop.plant.v0=18.0"]) == 0
    assert pd.read_csv(tmp_path / "o" / "results.csv")["loop_plant.v"].iloc[0] == 18.0


# ---- review: resource names, declared conversions, decimated sources --------------------------


def _export_and_compare(text: str, tmp_path, edit=None):
    """Run the run file ``text``, export it, (optionally edit the SSD), run the archive; returns
    (the yaml run, the ssp run, the export report, the SSD root)."""
    from lxml import etree

    run_file = tmp_path / "run.yaml"
    run_file.write_text(text)
    original = run_system(load_system(run_file))
    assert original.ok, original.error
    report = export_ssp(run_file, tmp_path / "run.ssp")
    ssp = report.path if edit is None else rewrite(report.path, tmp_path / "edited.ssp", edit)
    imported = run_system(load_system(ssp))
    assert imported.ok, imported.error
    with zipfile.ZipFile(ssp) as archive:
        root = etree.fromstring(archive.read(SSD))
    return original, imported, report, root


def test_resource_names_of_plants_controllers_and_sources_never_clash(built_fmus, tmp_path):
    # A source participant named like the plant's FMU file, and a plant FMU file named like a
    # registered controller: each used to overwrite the other's resources/<name>.fmu.
    plant = built_fmus["VehicleLongitudinal"]
    (tmp_path / "pi_speed.fmu").write_bytes(plant.read_bytes())
    text = f"""\
time: {{start: 0.0, stop: 2.0, step: 0.1}}
participants:
  plant: {{fmu: "{plant}"}}
  other: {{fmu: "{tmp_path / 'pi_speed.fmu'}", parameters: {{v0: 3.0}}}}
  ctrl: {{controller: pi_speed, parameters: {{kp: 0.5}}}}
  VehicleLongitudinal:
    source:
      theta: {{profile: constant, value: 0.01, unit: rad}}
      v_ref: {{profile: constant, value: 5.0, unit: m/s}}
connections:
  - {{from: VehicleLongitudinal.theta, to: plant.theta}}
  - {{from: VehicleLongitudinal.theta, to: other.theta}}
  - {{from: VehicleLongitudinal.v_ref, to: ctrl.v_ref}}
  - {{from: plant.v, to: ctrl.v}}
  - {{from: ctrl.u, to: plant.u}}
  - {{from: ctrl.u, to: other.u}}
"""
    original, imported, report, _ = _export_and_compare(text, tmp_path)
    sources = list(report.components.values())
    assert len({s.casefold() for s in sources}) == 4, report.components
    assert report.components == {"plant": "resources/VehicleLongitudinal.fmu",
                                 "other": "resources/pi_speed.fmu", "ctrl": "resources/pi_speed_2.fmu",
                                 "VehicleLongitudinal": "resources/VehicleLongitudinal_2.fmu"}
    with zipfile.ZipFile(report.path) as archive:
        names = archive.namelist()
    assert len(names) == len(set(names)) and all(s in names for s in sources)
    _assert_identical(original, imported, report.signal_map)


def test_a_declared_identity_connection_between_units_is_exported_unconverted(built_fmus, tmp_path):
    # scale: 1, offset: 0 declared in the run file passes degrees on as they are; the SSD must say
    # so (suppressUnitConversion), or an importer converts deg -> rad.
    text = f"""\
name: unitpass
time: {{start: 0.0, stop: 1.0, step: 0.1}}
participants:
  plant: {{fmu: "{built_fmus['VehicleLongitudinal']}"}}
  road: {{source: {{theta: {{profile: constant, value: 5.0, unit: deg}}}}}}
connections:
  - {{from: road.theta, to: plant.theta, scale: 1.0, offset: 0.0}}
record: [plant.a, plant.v, road.theta]
"""
    original, imported, report, root = _export_and_compare(text, tmp_path)
    theta = find(root, "ssd", "Connection", startElement="road", endElement="plant")
    assert theta.get("suppressUnitConversion") == "true" and len(theta) == 0
    _assert_identical(original, imported, report.signal_map)
    assert imported.frame["plant.a"].iloc[-1] > 5.0  # -g sin(5 rad) = +9.4: theta was not converted to rad


def test_a_decimated_source_round_trips_identically(built_fmus, tmp_path):
    text = f"""\
time: {{start: 0.0, stop: 1.0, step: 0.1}}
participants:
  plant: {{fmu: "{built_fmus['VehicleLongitudinal']}"}}
  road:
    step: 0.2
    source:
      u: {{profile: piecewise_linear, times: [0, 1], values: [0, 1], unit: m/s2}}
connections:
  - {{from: road.u, to: plant.u}}
record: [road.u, plant.v]
"""
    original, imported, report, root = _export_and_compare(text, tmp_path)
    road = find(root, "ssd", "Component", name="road")
    assert find(road, "osp", "StepSizeHint").get("value") == "0.2"
    _assert_identical(original, imported, report.signal_map)
    assert list(original.frame["road.u"][:4]) == [0.0, 0.0, 0.2, 0.2]

    # An importer that ignores the hint steps the table FMU at T_s: it holds on its own grid.
    def drop_hint(root):
        component = find(root, "ssd", "Component", name="road")
        component.remove(component.find(ns("ssd", "Annotations")))

    _, stepped_at_ts, _, _ = _export_and_compare(text, tmp_path, drop_hint)
    _assert_identical(original, stepped_at_ts, report.signal_map)


def test_an_infinite_parameter_round_trips_as_xs_double(built_fmus, tmp_path):
    text = f"""\
time: {{start: 0.0, stop: 2.0, step: 0.1}}
participants:
  plant: {{fmu: "{built_fmus['VehicleLongitudinal']}"}}
  ctrl: {{controller: pi_speed, parameters: {{u_min: -.inf}}}}
  road: {{source: {{v_ref: {{profile: constant, value: 5.0, unit: m/s}}}}}}
connections:
  - {{from: road.v_ref, to: ctrl.v_ref}}
  - {{from: plant.v, to: ctrl.v}}
  - {{from: ctrl.u, to: plant.u}}
"""
    original, imported, report, _ = _export_and_compare(text, tmp_path)
    with zipfile.ZipFile(report.path) as archive:
        ssv = archive.read("resources/ctrl.ssv").decode()
    assert '<ssv:Real value="-INF"/>' in ssv
    _assert_identical(original, imported, report.signal_map)
