"""``cosim export-ssp --flat``: what libcosim and Ecos read, checked in both.

Neither reads nested systems (libcosim takes every element of the top system as a component with
a ``source``) or Enumeration / Binary connectors (libcosim aborts the process on one). A nested
system written here (tests/support/ssp_writer.py: ``real_nested_ssd``) is imported, exported flat
and run in libcosim and Ecos against cosim's Jacobi run of the nested original. libcosim agrees
exactly. Ecos reads a direct-feedthrough output after the step's input transfer (as in
tests/ssp/test_ssp_interop.py), so ``mid.a.y2 = 1.5 ball.h`` leads by one step there.
"""

from __future__ import annotations

import zipfile

import numpy as np
import pytest
from project import require_module
from ssp_writer import write_nested, write_real_nested

from cosim.cli import main
from cosim.export.ssp import SSPExportError, export_ssp
from cosim.runner import run_system
from cosim.system import load_run_system

SIGNALS = ("ball.h", "mid.a.y1", "mid.a.y2", "mid.inner.b.y1")
FEEDTHROUGH = ("mid.a.y2",)  # y2 = u2 = 1.5 ball.h within the instant


@pytest.fixture
def nested_and_flat(zoo_fmus, tmp_path):
    source = write_real_nested(tmp_path / "real_nested.ssp", zoo_fmus)
    original = run_system(load_run_system(source, algorithm="jacobi"))
    assert original.ok, original.error
    return original, export_ssp(source, tmp_path / "flat.ssp", flat=True)


def test_a_flat_export_has_one_system_of_components_named_by_their_path(nested_and_flat):
    original, report = nested_and_flat
    with zipfile.ZipFile(report.path) as archive:
        ssd = archive.read("SystemStructure.ssd").decode()
    assert ssd.count("<ssd:System ") == 1 and 'name="mid_inner_b"' in ssd and 'name="mid_a"' in ssd
    assert report.signal_map["mid.inner.b.y1"] == "mid_inner_b.y1"
    assert any("inputs are the table FMU component 'top'" in w for w in report.warnings)
    assert any("outputs (top.y_out) are not written" in w for w in report.warnings)
    again = run_system(load_run_system(report.path, algorithm="jacobi"))
    assert again.ok, again.error
    for signal in SIGNALS:  # cosim reads its flat export back to the same numbers
        np.testing.assert_array_equal(again.frame[report.signal_map[signal]].to_numpy(),
                                      original.frame[signal].to_numpy(), err_msg=signal)


@pytest.mark.parametrize("importer", ["libcosim", "ecos"])
def test_libcosim_and_ecos_run_the_flat_export_of_a_nested_system(nested_and_flat, importer):
    require_module("libcosimpy" if importer == "libcosim" else "ecospy", f"the {importer} check")
    from cosim.export.external import run_in_ecos, run_in_libcosim

    original, report = nested_and_flat
    run = (run_in_libcosim if importer == "libcosim" else run_in_ecos)(
        report.path, [report.signal_map[s] for s in SIGNALS])
    for signal in SIGNALS:
        ours = original.frame[signal].to_numpy()[1:]  # cosim records t_0; the importers from t_1
        theirs = run.values[report.signal_map[signal]]
        if importer == "ecos" and signal in FEEDTHROUGH:
            ours, theirs = ours[1:], theirs[:-1]  # read after the transfer: one step ahead
        assert np.abs(theirs - ours).max() <= 1e-12, (importer, signal, float(np.abs(theirs - ours).max()))
    assert np.ptp(original.frame["mid.a.y2"]) > 0.1  # the ball moves: a real comparison


def test_a_flat_export_refuses_an_enumeration_connection_by_name(zoo_fmus, tmp_path):
    source = write_nested(tmp_path / "typed" / "sys", zoo_fmus)
    with pytest.raises(SSPExportError, match=r"--flat: connection src\.mode -> mid\.inner\.e\.enum_in is of type "
                                             r"Enumeration, which libcosim and Ecos do not read"):
        export_ssp(source, tmp_path / "typed_flat.ssp", flat=True)
    assert not (tmp_path / "typed_flat.ssp").exists()


def test_a_flat_export_leaves_out_unconnected_enumerations_and_warns_of_value_maps(zoo_fmus, tmp_path):
    run_file = tmp_path / "types.yaml"
    run_file.write_text(f"""\
time: {{start: 0, stop: 1, step: 0.1}}
participants:
  src: {{fmu: "{zoo_fmus['ZooTypes']}"}}
  e: {{fmu: "{zoo_fmus['ZooTypes']}"}}
connections:
  - {{from: src.flag, to: e.bool_in, map: {{true: false, false: true}}}}
  - {{from: src.steps, to: e.int_in}}
  - {{from: src.label, to: e.string_in}}
""")
    report = export_ssp(run_file, tmp_path / "types_flat.ssp", flat=True)
    with zipfile.ZipFile(report.path) as archive:
        ssd = archive.read("SystemStructure.ssd").decode()
    assert "ssc:Enumeration" not in ssd and "<ssc:Integer" in ssd and "<ssc:String" in ssd
    assert any("Boolean mapping transformation, which libcosim ignores" in w for w in report.warnings), report.warnings
    again, yaml_run = run_system(load_run_system(report.path)), run_system(load_run_system(run_file))
    assert again.ok and yaml_run.ok
    for column in ("e.bool_out", "e.int_out", "e.string_out"):  # the typed values survive the flat form
        assert again.frame[column].tolist() == yaml_run.frame[column].tolist(), column


def test_the_cli_takes_flat_and_clashing_names_are_refused(zoo_fmus, tmp_path, capsys):
    source = write_real_nested(tmp_path / "real_nested.ssp", zoo_fmus)
    assert main(["export-ssp", str(source), str(tmp_path / "cli_flat.ssp"), "--flat"]) == 0
    assert "mid_inner_b <- resources/ZooFeedthrough.fmu" in capsys.readouterr().out
    text = zipfile.ZipFile(source).read("SystemStructure.ssd").decode()
    clash = tmp_path / "clash.ssp"  # a top-level component named like the flattened mid.a
    with zipfile.ZipFile(source) as original, zipfile.ZipFile(clash, "w") as out:
        for item in original.namelist():
            if item != "SystemStructure.ssd":
                out.writestr(item, original.read(item))
        out.writestr("SystemStructure.ssd", text.replace('<ssd:Component name="ball"', '<ssd:Component name="mid_a"')
                     .replace('startElement="ball"', 'startElement="mid_a"'))
    assert main(["export-ssp", str(clash), str(tmp_path / "clash_flat.ssp"), "--flat"]) == 1
    assert "participants 'mid_a' and 'mid.a' would both be component 'mid_a'" in capsys.readouterr().err
