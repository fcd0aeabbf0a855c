"""``fmu: builtin:NAME``: cosim's plants by name, built on first use and again when their sources
change, or taken prebuilt. Runs on a copy of ``fmus/`` (the real sources, the real compiler), with
cosim.resources pointed at it, so the checkout's own build folder is not touched."""

from __future__ import annotations

import shutil
import zipfile

import pytest
from project import ROOT
from ssp_tools import rewrite

from cosim import resources
from cosim.fmubuild import builtin
from cosim.runner import run_system
from cosim.scenario import parse_run_text
from cosim.system import build_system


@pytest.fixture
def sources(tmp_path, monkeypatch):
    """A copy of fmus/ (no builds) as cosim's sources, its builds in tmp_path/cache."""
    copy = tmp_path / "fmus"
    shutil.copytree(ROOT / "fmus", copy, ignore=shutil.ignore_patterns("build", "prebuilt"))
    real = resources.data_dir
    monkeypatch.setattr(resources, "data_dir", lambda name: copy if name == "fmus" else real(name))
    monkeypatch.setattr(resources, "build_dir", lambda: tmp_path / "cache")
    yield copy


RUN = """\
kind: run
time: {{start: 0.0, stop: 1.0, step: 0.1}}
participants:
  plant: {{fmu: "{fmu}", parameters: {{v0: 12.0}}}}
record: [plant.v]
"""


def test_a_builtin_fmu_is_built_on_first_use_and_again_when_its_sources_change(sources, tmp_path):
    built = builtin.builtin_fmu("builtin:VehicleLongitudinal")
    assert built == tmp_path / "cache" / "VehicleLongitudinal.fmu" and built.is_file()
    assert built.with_name("VehicleLongitudinal.fmu.sources").read_text() == builtin.source_digest()
    first = built.stat().st_mtime_ns
    assert builtin.builtin_fmu("VehicleLongitudinal") == built and built.stat().st_mtime_ns == first  # current
    model = sources / "VehicleLongitudinal" / "model.c"
    model.write_text(model.read_text() + "\n/* edited */\n")  # seen by this process: no cache to clear
    assert builtin.builtin_fmu("builtin:VehicleLongitudinal") == built and built.stat().st_mtime_ns != first
    with zipfile.ZipFile(built) as archive:
        assert archive.read("sources/model.c").endswith(b"/* edited */\n")
    fmi3 = builtin.builtin_fmu("builtin:VehicleLongitudinal-fmi3")
    assert fmi3.name == "VehicleLongitudinal-fmi3.fmu"
    shutil.rmtree(tmp_path / "cache")  # a cleaned cache while the process runs: built again
    assert builtin.builtin_fmu("builtin:VehicleLongitudinal") == built and built.is_file()


def test_a_run_file_names_a_builtin_fmu_from_any_folder(sources, tmp_path):
    folder = tmp_path / "anywhere" / "else"
    system = build_system(parse_run_text(RUN.format(fmu="builtin:VehicleLongitudinal-fmi3"), folder / "r.yaml"))
    result = run_system(system)
    assert result.ok, result.error
    assert result.frame["plant.v"].iloc[0] == 12.0 and len(result.frame) == 11


def test_an_unknown_name_lists_the_builtin_fmus_with_a_did_you_mean(sources, tmp_path):
    from cosim.errors import ConfigError

    with pytest.raises(ConfigError) as info:
        build_system(parse_run_text(RUN.format(fmu="builtin:BicycleLaterl"), tmp_path / "r.yaml"))
    message = str(info.value)
    assert "r.yaml:4 participants.plant.fmu: no built-in FMU named 'BicycleLaterl' (did you mean 'BicycleLateral'?)" \
        in message, message
    assert ("the built-in FMUs are BicycleLateral, BicycleNonlinear, StepperActuator, VehicleLongitudinal, "
            "VehicleLongitudinalWheel (FMI 2.0), each also as NAME-fmi3 (FMI 3.0)") in message
    assert not (tmp_path / "cache").exists()  # nothing built for a typo


def test_the_prebuilt_fmu_is_used_while_its_sources_are_current(sources, tmp_path):
    """A release wheel's prebuilt FMUs (fmus/prebuilt/, stamped SOURCES.sha256) are used without a
    compiler; one without this machine's binary, or from other sources, is not."""
    from cosim.fmubuild import build_all

    prebuilt = sources / "prebuilt"
    build_all(["StepperActuator"], source_dir=sources, build_dir=prebuilt)
    (prebuilt / builtin.PREBUILT_STAMP).write_text(builtin.source_digest() + "\n")
    assert builtin.builtin_fmu("builtin:StepperActuator") == prebuilt / "StepperActuator.fmu"
    assert not (tmp_path / "cache" / "StepperActuator.fmu").exists()

    (prebuilt / builtin.PREBUILT_STAMP).write_text("0" * 64 + "\n")  # built from other sources
    assert builtin.builtin_fmu("builtin:StepperActuator") == tmp_path / "cache" / "StepperActuator.fmu"

    (prebuilt / builtin.PREBUILT_STAMP).write_text(builtin.source_digest() + "\n")
    stripped = prebuilt / "StepperActuator-fmi3.fmu"  # no binary for this machine
    binaries = tuple(n for n in zipfile.ZipFile(stripped).namelist() if n.startswith("binaries/"))
    rewrite(stripped, tmp_path / "stripped.fmu", drop=binaries).replace(stripped)
    assert builtin.builtin_fmu("builtin:StepperActuator-fmi3") == tmp_path / "cache" / "StepperActuator-fmi3.fmu"


def test_a_suite_matrix_names_a_builtin_fmu(sources, tmp_path, built_fmus):
    from cosim.validate.suite import load_suite

    base = tmp_path / "base.yaml"
    base.write_text(RUN.format(fmu=built_fmus["VehicleLongitudinal"]))
    suite = tmp_path / "suite.yaml"
    entries = ('{label: wheel, fmu: {plant: "builtin:VehicleLongitudinalWheel"}}',
               '{label: typo, fmu: {plant: "builtin:VehicleLongitudinalWhee"}}')
    text = ("kind: suite\nname: twin\nbase: base.yaml\nmatrix:\n  - plant:\n{entries}"
            "criteria: [{{name: moves, expr: 'final(plant.v) > 0'}}]\n")
    suite.write_text(text.format(entries="".join(f"      - {e}\n" for e in entries)))
    from cosim.errors import ConfigError

    with pytest.raises(ConfigError, match=r"suite.yaml:7 matrix\[0\].plant\[1\].fmu.plant: no built-in FMU named "
                                          r"'VehicleLongitudinalWhee' \(did you mean 'VehicleLongitudinalWheel'\?\)"):
        load_suite(suite)
    suite.write_text(text.format(entries=f"      - {entries[0]}\n"))
    (run,) = load_suite(suite).runs
    assert run.fmus == {"plant": str(tmp_path / "cache" / "VehicleLongitudinalWheel.fmu")}
