"""SSPs as other tools write them, written here (tests/support/ssp_writer.py): a three-level nested
system with system connectors at every level, system and component parameter bindings with a
parameter mapping, Boolean / Enumeration / Integer mapping transformations and a Model Exchange
component; as an archive, a folder and a bare .ssd. Each matches its flat YAML twin bit for bit."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
from ssp_writer import FLAT_NAMES, flat_twin, nested_ssd, write_nested

from cosim.cli import main
from cosim.runner import run_system
from cosim.scenario import parse_run_text
from cosim.ssp import load_ssp_run
from cosim.system import build_system, load_run_system


def flat_result(zoo_fmus, tmp_path, algorithm):
    return run_system(build_system(parse_run_text(flat_twin(zoo_fmus, algorithm), tmp_path / "flat.yaml")))


@pytest.mark.parametrize("kind", ["archive", "folder", "ssd"])
@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_a_nested_system_equals_its_flat_twin_bit_for_bit(zoo_fmus, tmp_path, kind, algorithm):
    source = write_nested(tmp_path / "nested" / "sys", zoo_fmus, kind)
    result = run_system(load_run_system(source, algorithm=algorithm))
    assert result.ok, result.error
    flat = flat_result(zoo_fmus, tmp_path, algorithm)
    assert flat.ok, flat.error
    compared = 0
    for column in flat.frame.columns:
        participant, _, variable = column.partition(".")
        if participant not in FLAT_NAMES:
            continue
        nested = f"{FLAT_NAMES[participant]}.{variable}"
        assert np.array_equal(result.frame[nested].to_numpy(), flat.frame[column].to_numpy()), nested
        compared += 1
    assert compared >= 25  # every output of the five FMU participants
    # the top-level output is recorded under the system's name; its input comes from its binding
    assert np.array_equal(result.frame["top.y_out"].to_numpy(), result.frame["mid.inner.b.y1"].to_numpy())
    assert (result.frame["top.k_in"] == 1.25).all()


def test_bindings_mappings_and_transformations_do_what_the_standard_says(zoo_fmus, tmp_path):
    spec = load_ssp_run(write_nested(tmp_path / "n" / "sys", zoo_fmus))
    parameters = {p.name: p.parameters for p in spec.participants}
    assert parameters["mid.a"] == {"k": 0.75}
    assert parameters["mid.inner.b"] == {"k": 0.3, "c": 1.0}  # mid's 0.3 beats b's own 0.25; 0.1 x 10 via .ssm
    interfaces = {p.name: p.interface for p in spec.participants}
    assert interfaces["mid.inner.ball"] == "model-exchange"
    by_target = {c.target: c for c in spec.connections}
    assert (by_target["mid.a.u1"].scale, by_target["mid.a.u1"].offset) == (2.0, 0.5)
    assert by_target["mid.a.u1"].source == "top.k_in"
    assert by_target["mid.inner.e.bool_in"].mapping == ((True, False), (False, True))
    assert by_target["mid.inner.e.enum_in"].mapping == ((1, 3), (3, 1))  # Off <-> Fast, as the FMUs' values
    assert by_target["mid.inner.e.int_in"].mapping == ((1, 100),)
    assert spec.aliases == (("top.y_out", "mid.inner.b.y1"),)
    result = run_system(build_system(spec))
    flag, negated = result.frame["src.flag"].to_numpy(), result.frame["mid.inner.e.bool_out"].to_numpy()
    assert np.array_equal(negated[1:], ~flag[:-1])  # src.flag has no feedthrough: e sees its value at t_k


def test_cosim_run_takes_a_folder_and_a_bare_ssd_and_never_reads_them_as_yaml(zoo_fmus, tmp_path):
    folder = write_nested(tmp_path / "a" / "sys", zoo_fmus, "folder")
    assert main(["run", str(folder), "--out", str(tmp_path / "o1"), "-q"]) == 0
    ssd = write_nested(tmp_path / "b" / "sys", zoo_fmus, "ssd")
    assert main(["run", str(ssd), "--out", str(tmp_path / "o2"), "-q"]) == 0
    assert main(["check", str(ssd), "--static"]) == 0
    meta = json.loads((tmp_path / "o2" / "run.json").read_text())
    assert meta["aliases"] == {"top.y_out": "mid.inner.b.y1"}


def test_an_archive_may_not_reach_outside_itself_but_a_folder_may(zoo_fmus, tmp_path, capsys):
    folder = write_nested(tmp_path / "a" / "sys", zoo_fmus, "folder")  # sources ../fmus/*.fmu
    import zipfile

    archive = tmp_path / "escaping.ssp"
    with zipfile.ZipFile(archive, "w") as zf:
        for file in sorted(folder.rglob("*")):
            if file.is_file():
                zf.write(file, file.relative_to(folder).as_posix())
    assert main(["check", str(archive), "--static"]) == 1
    assert "source '../fmus/ZooTypes.fmu' points outside the archive" in capsys.readouterr().err


def test_missing_experiment_values_come_from_the_fmus_and_are_noted(zoo_fmus, tmp_path):
    source = write_nested(tmp_path / "n" / "sys", zoo_fmus, "folder")
    text = (source / "SystemStructure.ssd").read_text()
    (source / "SystemStructure.ssd").write_text(re.sub(r' stopTime="1"', "", text).replace(' step="0.1"', ""))
    spec = load_ssp_run(source)
    assert spec.time.stop == 3.0 and spec.time.step == 0.01  # ZooBouncingBall's stopTime; the smallest stepSize
    assert any("latest DefaultExperiment stopTime of the FMUs" in note for note in spec.notes)
    assert any("smallest DefaultExperiment stepSize of the FMUs" in note for note in spec.notes)
    result = run_system(build_system(spec), tmp_path / "out")
    assert result.ok and json.loads((tmp_path / "out" / "run.json").read_text())["notes"] == list(spec.notes)


def test_ssp1_namespaces_with_version_2_0_are_read_as_omsimulator_writes_them(zoo_fmus, tmp_path):
    source = write_nested(tmp_path / "n" / "sys", zoo_fmus, "folder")
    (source / "SystemStructure.ssd").write_text(nested_ssd({"feedthrough": "../fmus/ZooFeedthrough.fmu",
                                                            "types": "../fmus/ZooTypes.fmu",
                                                            "ball": "../fmus/ZooBouncingBall.fmu"}, version="2.0"))
    assert run_system(load_run_system(source)).ok


def test_libcosim_s_fixed_step_algorithm_runs_as_jacobi(zoo_fmus, tmp_path):
    """An SSP whose annotation names OSP's fixed-step master runs as that master does: a pair of
    direct-feedthrough FMUs in a loop, which Gauss-Seidel would refuse, runs."""
    folder = tmp_path / "osp"
    folder.mkdir()
    fmu = zoo_fmus["ZooFeedthrough"]
    (folder / "SystemStructure.ssd").write_text(f"""<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" version="1.0" name="osp">
  <ssd:System name="root"><ssd:Elements>
    <ssd:Component name="a" source="{fmu}"><ssd:Connectors><ssd:Connector name="u1" kind="input"/>
      <ssd:Connector name="y1" kind="output"/></ssd:Connectors></ssd:Component>
    <ssd:Component name="b" source="{fmu}"><ssd:Connectors><ssd:Connector name="u1" kind="input"/>
      <ssd:Connector name="y1" kind="output"/></ssd:Connectors></ssd:Component>
  </ssd:Elements><ssd:Connections>
    <ssd:Connection startElement="a" startConnector="y1" endElement="b" endConnector="u1"/>
    <ssd:Connection startElement="b" startConnector="y1" endElement="a" endConnector="u1"/>
  </ssd:Connections></ssd:System>
  <ssd:DefaultExperiment startTime="0" stopTime="1"><ssd:Annotations>
    <ssc:Annotation type="com.opensimulationplatform"><osp:Algorithm
        xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations"><osp:FixedStepAlgorithm baseStepSize="0.1"/>
    </osp:Algorithm></ssc:Annotation></ssd:Annotations></ssd:DefaultExperiment>
</ssd:SystemStructureDescription>
""")
    spec = load_ssp_run(folder)
    assert spec.algorithm == "jacobi"
    assert run_system(build_system(spec)).ok


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_a_nested_system_exports_and_imports_back_identically(zoo_fmus, tmp_path, algorithm):
    from cosim.export.ssp import export_ssp

    source = write_nested(tmp_path / "n" / "sys", zoo_fmus)
    first = export_ssp(source, tmp_path / "again.ssp").path
    second = export_ssp(first, tmp_path / "again2.ssp").path
    original = run_system(load_run_system(source, algorithm=algorithm))
    again = run_system(load_run_system(first, algorithm=algorithm))
    assert original.ok and again.ok
    assert list(again.frame.columns) == list(original.frame.columns)
    assert again.frame.equals(original.frame)  # every participant name, type and value
    import zipfile

    def ssd(path):
        with zipfile.ZipFile(path) as archive:
            return re.sub(r'generationDateAndTime="[^"]*"', "", archive.read("SystemStructure.ssd").decode())

    assert ssd(first) == ssd(second)  # the export of an export is the same archive
    assert "<ssd:System name=\"inner\">" in ssd(first) and 'implementation="ModelExchange"' in ssd(first)


def test_fmus_with_enumeration_string_and_boolean_variables_export_with_their_maps(zoo_fmus, tmp_path):
    from cosim.export.ssp import export_ssp

    run_file = tmp_path / "types.yaml"
    run_file.write_text(f"""\
time: {{start: 0, stop: 1, step: 0.1}}
participants:
  src: {{fmu: "{zoo_fmus['ZooTypes']}", parameters: {{prefix: "n=", mode0: Fast}}}}
  e: {{fmu: "{zoo_fmus['ZooTypes']}"}}
connections:
  - {{from: src.flag, to: e.bool_in, map: {{true: false, false: true}}}}
  - {{from: src.mode, to: e.enum_in, map: {{1: 3, 3: 1}}}}
  - {{from: src.label, to: e.string_in}}
  - {{from: src.steps, to: e.int_in}}
""")
    archive = export_ssp(run_file, tmp_path / "types.ssp").path
    yaml_run = run_system(load_run_system(run_file))
    ssp_run = run_system(load_run_system(archive))
    assert yaml_run.ok and ssp_run.ok
    assert ssp_run.frame.equals(yaml_run.frame)
    assert (ssp_run.frame["e.string_out"].iloc[-1], ssp_run.frame["src.mode"].iloc[0]) == ("n=9", 3)
