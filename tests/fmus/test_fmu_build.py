"""The FMU build (cosim.fmubuild.build_all) and the built archives: validity, completeness of
sources/, incremental rebuilds, compile errors, exported symbols."""

from __future__ import annotations

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu
from fmu_driver import ALL_FMUS, PLANTS, Plant
from project import ROOT

from cosim.errors import CosimError, FMUBuildError
from cosim.fmubuild import BuildResult, build_all, default_source_dir


def test_build_all_returns_both_versions_of_every_plant(built_fmus):
    assert set(built_fmus) == set(ALL_FMUS)
    for stem, path in built_fmus.items():
        assert path == default_source_dir() / "build" / f"{stem}.fmu"
        version = read_model_description(str(path)).fmiVersion
        assert version == ("3.0" if stem.endswith("-fmi3") else "2.0")


def test_second_build_is_incremental(built_fmus):
    """Unchanged inputs: rebuilt=False for every FMU and the files are not touched."""
    before = {p: p.stat().st_mtime_ns for p in built_fmus.values()}
    results = build_all()
    assert all(isinstance(r, BuildResult) and not r.rebuilt for r in results)
    assert {r.path: r.path.stat().st_mtime_ns for r in results if r.group == "plant"} == before
    plants = [(r.name, r.fmi_version) for r in results if r.group == "plant"]
    assert plants == [(p, v) for p in sorted(PLANTS) for v in (2, 3)]
    assert [r.group for r in results] == sorted(r.group for r in results)  # plants first, then the zoo


@pytest.fixture
def source_copy(tmp_path) -> Path:
    """A private copy of fmus/ (framework and one plant) to break and rebuild."""
    src = default_source_dir()
    dst = tmp_path / "fmus"
    shutil.copytree(src / "framework", dst / "framework")
    shutil.copytree(src / "BicycleLateral", dst / "BicycleLateral")
    return dst


def test_changed_source_rebuilds_only_that_target_and_keeps_the_token(source_copy, tmp_path):
    build = tmp_path / "out"
    first = build_all(source_dir=source_copy, build_dir=build)
    assert [r.rebuilt for r in first] == [True, True]
    model_c = source_copy / "BicycleLateral" / "model.c"
    model_c.write_text(model_c.read_text() + "\n/* a comment changes the hash */\n")
    second = build_all(source_dir=source_copy, build_dir=build)
    assert [r.rebuilt for r in second] == [True, True]
    assert {r.input_hash for r in first}.isdisjoint(r.input_hash for r in second)
    # the interface did not change, so neither did the instantiation token
    assert (
        read_model_description(str(first[0].path)).guid
        == read_model_description(str(second[0].path)).guid
    )
    assert all(not r.rebuilt for r in build_all(source_dir=source_copy, build_dir=build))
    assert all(r.rebuilt for r in build_all(source_dir=source_copy, build_dir=build, force=True))


def test_changed_definition_changes_the_instantiation_token(source_copy, tmp_path):
    build = tmp_path / "out"
    before = read_model_description(
        str(build_all(source_dir=source_copy, build_dir=build)[0].path)
    ).guid
    yaml_file = source_copy / "BicycleLateral" / "model.yaml"
    yaml_file.write_text(yaml_file.read_text().replace("start: 1575", "start: 1600"))
    after = read_model_description(
        str(build_all(source_dir=source_copy, build_dir=build)[0].path)
    ).guid
    assert before != after


def test_compile_error_raises_with_the_compiler_output(source_copy, tmp_path):
    model_c = source_copy / "BicycleLateral" / "model.c"
    model_c.write_text(
        model_c.read_text().replace("mv->der_psi = mv->psidot;", "mv->der_psi = mv->no_such_field;")
    )
    with pytest.raises(FMUBuildError) as info:
        build_all(source_dir=source_copy, build_dir=tmp_path / "out")
    message = str(info.value)
    assert isinstance(info.value, CosimError)
    assert "compiling BicycleLateral" in message and "failed" in message
    assert "sources/model.c" in message and "no_such_field" in message  # the compiler's stderr
    assert not (tmp_path / "out" / "BicycleLateral.fmu").exists()


def test_warnings_are_errors(source_copy, tmp_path):
    """The build compiles with -Wall -Wextra -Wpedantic -Werror: a warning fails it."""
    model_c = source_copy / "BicycleLateral" / "model.c"
    model_c.write_text(
        model_c.read_text().replace(
            "double lf = mv->lf", "double unused_value = 1.0;\n    double lf = mv->lf"
        )
    )
    with pytest.raises(FMUBuildError, match="unused_value"):
        build_all(source_dir=source_copy, build_dir=tmp_path / "out")


def test_invalid_definition_lists_every_problem(source_copy, tmp_path):
    yaml_file = source_copy / "BicycleLateral" / "model.yaml"
    text = (
        yaml_file.read_text()
        .replace("vr: 11\n", "vr: 10\n")
        .replace("unit: kg.m2", "unit: furlong")
    )
    yaml_file.write_text(text.replace("depends: [ydot, psi]", "depends: [ydot, nothing]", 1))
    with pytest.raises(FMUBuildError) as info:
        build_all(source_dir=source_copy, build_dir=tmp_path / "out")
    message = str(info.value)
    assert "3 problem(s)" in message
    assert "value reference 10 of 'ydot' is already used by 'y'" in message
    assert "unit 'furlong'" in message
    assert "depends on 'nothing'" in message


def test_unknown_plant_and_bad_jobs_are_rejected():
    with pytest.raises(FMUBuildError, match="unknown plant.*NoSuchPlant.*BicycleLateral"):
        build_all(names=["NoSuchPlant"])
    with pytest.raises(FMUBuildError, match="jobs"):
        build_all(jobs=0)


@pytest.mark.parametrize("stem", ALL_FMUS)
def test_fmpy_validation_finds_no_problems(built_fmus, stem):
    assert validate_fmu(str(built_fmus[stem])) == []


def test_fmpy_validate_command_line(built_fmus):
    """`fmpy validate` exits with the number of problems: 0."""
    for stem in ("VehicleLongitudinal", "StepperActuator-fmi3"):
        done = subprocess.run(
            [sys.executable, "-m", "fmpy", "validate", str(built_fmus[stem])],
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert done.returncode == 0, done.stdout + done.stderr
        assert "No problems found" in done.stdout


@pytest.mark.parametrize("stem", ALL_FMUS)
def test_archive_layout(built_fmus, stem):
    import fmpy

    name = stem.removesuffix("-fmi3")
    fmi3 = stem.endswith("-fmi3")
    platform = fmpy.platform_tuple if fmi3 else fmpy.platform
    with zipfile.ZipFile(built_fmus[stem]) as zf:
        names = set(zf.namelist())
    assert f"binaries/{platform}/{name}{fmpy.sharedLibraryExtension}" in names
    headers = (
        ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h")
        if fmi3
        else ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h")
    )
    expected_sources = {
        "model.c",
        "variables.c",
        "variables.h",
        "model.h",
        "fmu_core.c",
        "fmu_core.h",
        "fmu_types.h",
        f"fmi{3 if fmi3 else 2}Functions.c",
        *headers,
    }
    assert {
        n.removeprefix("sources/") for n in names if n.startswith("sources/")
    } >= expected_sources
    assert ("sources/buildDescription.xml" in names) == fmi3
    md = read_model_description(str(built_fmus[stem]))
    files = md.buildConfigurations[0].sourceFileSets[0].sourceFiles
    assert sorted(files) == sorted(f for f in expected_sources if f.endswith(".c"))


@pytest.mark.parametrize("stem", ALL_FMUS)
def test_only_fmi_functions_are_exported(built_fmus, stem, tmp_path):
    """-fvisibility=hidden: the shared library exports the FMI API and nothing else."""
    import fmpy

    name = stem.removesuffix("-fmi3")
    prefix = "fmi3" if stem.endswith("-fmi3") else "fmi2"
    with zipfile.ZipFile(built_fmus[stem]) as zf:
        binary = next(n for n in zf.namelist() if n.startswith("binaries/"))
        zf.extract(binary, tmp_path)
    assert binary.endswith(name + fmpy.sharedLibraryExtension)
    nm = shutil.which("nm")
    assert nm, "nm (binutils) is installed with the C compiler"
    out = subprocess.run(
        [nm, "-D", "--defined-only", str(tmp_path / binary)],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    symbols = {line.split()[-1] for line in out.splitlines() if line.split()[1:2] == ["T"]}
    assert symbols and all(s.startswith(prefix) for s in symbols), sorted(symbols)
    assert {
        f"{prefix}Instantiate" if prefix == "fmi2" else "fmi3InstantiateCoSimulation",
        f"{prefix}DoStep",
        f"{prefix}GetFMUstate" if prefix == "fmi2" else "fmi3GetFMUState",
    } <= symbols


@pytest.mark.parametrize("stem", ALL_FMUS)
def test_sources_compile_warning_free_on_their_own(built_fmus, stem, tmp_path):
    """sources/ is complete: it compiles alone with strict flags and no warnings at all."""
    from cosim.fmubuild.build import find_compiler

    with zipfile.ZipFile(built_fmus[stem]) as zf:
        zf.extractall(tmp_path, [n for n in zf.namelist() if n.startswith("sources/")])
    src = tmp_path / "sources"
    done = subprocess.run(
        [
            find_compiler()[0],
            "-std=c99",
            "-fsyntax-only",
            "-Wall",
            "-Wextra",
            "-Wpedantic",
            "-Wshadow",
            "-I",
            str(src),
            *map(str, sorted(src.glob("*.c"))),
        ],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0 and done.stderr == "", done.stderr


def _source_only_copy(fmu: Path, target: Path) -> Path:
    with zipfile.ZipFile(fmu) as zin, zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            if not item.filename.startswith("binaries/"):
                zout.writestr(item, zin.read(item.filename))
    return target


@pytest.mark.parametrize(
    "stem",
    ["VehicleLongitudinal", "VehicleLongitudinal-fmi3", "BicycleLateral", "StepperActuator-fmi3"],
)
def test_fmpy_compile_builds_a_working_binary_from_sources(built_fmus, stem, tmp_path):
    """`fmpy compile` (CMake) on a copy without binaries/ yields an FMU that gives the same
    results as ours (1e-12: different optimisation flags may change the last bits)."""
    if shutil.which("cmake") is None:
        pytest.fail("cmake is needed by fmpy compile")
    copy = _source_only_copy(built_fmus[stem], tmp_path / f"{stem}.fmu")
    with zipfile.ZipFile(copy) as zf:
        assert not any(n.startswith("binaries/") for n in zf.namelist())
    done = subprocess.run(
        [sys.executable, "-m", "fmpy", "compile", str(copy)],
        capture_output=True,
        text=True,
        timeout=600,
        cwd=tmp_path,
    )
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    assert validate_fmu(str(copy)) == []
    outputs = [
        v.name for v in read_model_description(str(copy)).modelVariables if v.causality == "output"
    ]
    results = []
    for path in (built_fmus[stem], copy):
        with Plant(path) as plant:
            plant.initialize(**({"v0": 3.0} if "Vehicle" in stem else {}))
            first_input = next(v.name for v in plant.md.modelVariables if v.causality == "input")
            results.append(
                plant.run(0.0, 0.01, 100, tuple(outputs), lambda t: {first_input: 0.1 + 0.05 * t})
            )
    assert results[0] == pytest.approx(results[1], rel=1e-12, abs=1e-12)


def test_every_fmu_built_carries_the_licence(built_fmus, zoo_fmus):
    """cosim's licence (BSD-2-Clause, LICENSE) in documentation/licenses/ of every plant and zoo FMU,
    FMI 2.0 and 3.0 (and FMI 1.0 for the zoo), and nothing else of a third party there."""
    licence = (ROOT / "LICENSE").read_bytes()
    fmus = {**built_fmus, **zoo_fmus}
    assert len(fmus) >= 20
    for name, fmu in fmus.items():
        with zipfile.ZipFile(fmu) as archive:
            assert archive.read("documentation/licenses/LICENSE.txt") == licence, name
            listed = [n for n in archive.namelist() if n.startswith("documentation/")]
        assert listed == ["documentation/licenses/LICENSE.txt"], (name, listed)
