"""Binaries for every desktop platform, checked without running them and run where they can be.

The plant FMUs are cross-built with zig for all five platforms into a session build folder; each
binary is read with LIEF (format, architecture, FMI exports, libraries, undefined symbols) and
every FMU passes ``fmpy validate``. The C host (fmus/host/cosim_host.c) runs the plants natively,
under qemu-aarch64 and under wine, against cosim's Jacobi run of the same FMUs: the native host
gives cosim's numbers bit for bit, the emulated ones within 1e-12 (their C libraries' sin, cos,
tanh, exp differ from glibc's on x86_64 in the last bits).
"""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from cosim_process import run
from project import ROOT, require_module, require_program

from cosim.cli import main
from cosim.errors import FMUBuildError
from cosim.fmubuild import build_all
from cosim.fmubuild.binaries import check_binary, check_fmu_binaries, fmi_functions
from cosim.fmubuild.platforms import PLATFORMS, resolve_platforms
from cosim.runner import run_system
from cosim.scenario import parse_run_text
from cosim.system import build_system

PLANTS = ["BicycleLateral", "BicycleNonlinear", "StepperActuator", "VehicleLongitudinal", "VehicleLongitudinalWheel"]
FOLDERS = {2: {"linux64", "aarch64-linux", "win64", "darwin64"}, 3: set(PLATFORMS)}


@pytest.fixture(scope="session")
def cross_build(tmp_path_factory):
    require_module("ziglang", "cross-compiling the FMUs")
    require_module("lief", "checking the cross-built binaries")
    build_dir = tmp_path_factory.mktemp("cross")
    results = build_all(PLANTS, build_dir=build_dir, platforms="all")
    return build_dir, {r.path.stem: r.path for r in results}


def test_every_plant_has_a_binary_for_every_platform_and_loaders_find_what_they_need(cross_build):
    _, fmus = cross_build
    assert len(fmus) == 2 * len(PLANTS)
    for stem, fmu in fmus.items():
        version = 3 if stem.endswith("-fmi3") else 2
        with zipfile.ZipFile(fmu) as archive:
            names = archive.namelist()
        folders = {n.split("/")[1] for n in names if n.startswith("binaries/")}
        assert folders == FOLDERS[version], stem
        assert any(n.startswith("sources/") and n.endswith(".c") for n in names), stem  # sources stay
        assert check_fmu_binaries(fmu) == [], stem


def test_the_universal_macos_binary_has_both_slices(cross_build):
    from cosim.fmubuild.binaries import inspect_binary

    _, fmus = cross_build
    with zipfile.ZipFile(fmus["VehicleLongitudinal"]) as archive:
        data = archive.read("binaries/darwin64/VehicleLongitudinal.dylib")
    path = Path(cross_build[0]) / "universal.dylib"
    path.write_bytes(data)
    info = inspect_binary(path)
    assert info.format == "Mach-O" and sorted(info.machines) == ["aarch64", "x86_64"]
    assert fmi_functions(2) <= info.exported and info.libraries == ("/usr/lib/libSystem.B.dylib",)


@pytest.mark.parametrize("stem", ["VehicleLongitudinal", "BicycleNonlinear-fmi3"])
def test_cross_built_fmus_pass_fmpy_validate(cross_build, stem):
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(cross_build[1][stem])) == []


def _tiny_library(tmp_path, target: str, body: str, *flags: str) -> Path:
    source = tmp_path / "tiny.c"
    source.write_text(body)
    out = tmp_path / f"tiny-{target}.so"
    subprocess.run([sys.executable, "-m", "ziglang", "cc", "-target", target, "-shared", "-fPIC", str(source),
                    "-o", str(out), *flags], check=True, capture_output=True, timeout=300)
    return out


def test_the_binary_check_names_what_a_loader_would_miss(cross_build, tmp_path):
    arm = _tiny_library(tmp_path, "aarch64-linux-gnu.2.17", "int f(void) { return 1; }\n")
    problems = check_binary(arm, "linux64", 2)
    assert any("built for aarch64, expected x86_64" in p for p in problems), problems
    assert any("does not export 44 FMI function(s): fmi2CancelStep" in p for p in problems), problems
    undefined = _tiny_library(tmp_path, "x86_64-linux-gnu.2.17",
                              "extern double not_in_libc(double);\ndouble f(double x) { return not_in_libc(x); }\n")
    assert any("undefined symbols no library provides: not_in_libc" in p for p in check_binary(undefined, "linux64", 2))
    extra = tmp_path / "libextra.so"
    _tiny_library(tmp_path, "x86_64-linux-gnu.2.17", "int g(void) { return 2; }\n").rename(extra)
    linked = _tiny_library(tmp_path, "x86_64-linux-gnu.2.17", "int g(void);\nint f(void) { return g(); }\n",
                           f"-L{tmp_path}", "-lextra")
    assert any("needs libraries beyond the C library: libextra.so" in p for p in check_binary(linked, "linux64", 2))
    assert check_binary(arm, "linux32", 2) == ["binaries/linux32: not a platform folder of FMI 2.0"]


def test_platform_lists_are_checked_by_name(capsys):
    assert [p.name for p in resolve_platforms("all")][0] == "x86_64-linux"  # the native platform first
    assert [p.name for p in resolve_platforms("x86_64-windows,native")] == ["x86_64-linux", "x86_64-windows"]
    with pytest.raises(FMUBuildError, match="unknown platform 'win64': use native, all or any of x86_64-linux"):
        resolve_platforms("win64")
    assert main(["build-fmus", "--platforms", "riscv64-linux"]) == 1
    assert "unknown platform 'riscv64-linux'" in capsys.readouterr().err


def test_a_native_build_keeps_an_fmu_built_for_more_platforms(cross_build):
    build_dir, fmus = cross_build
    again = build_all(["StepperActuator"], build_dir=build_dir)  # native: nothing to do
    assert [r.rebuilt for r in again] == [False, False]
    assert check_fmu_binaries(fmus["StepperActuator"]) == []
    assert "win64" in {n.split("/")[1] for n in zipfile.ZipFile(fmus["StepperActuator"]).namelist()
                       if n.startswith("binaries/")}


# -- the C host ----------------------------------------------------------------------------------

CHAIN = """\
time: {{stop: 3.0, step: 0.01}}
algorithm: jacobi
participants:
  actuator: {{fmu: "{actuator}", parameters: {{gear_ratio: 5.0, microsteps: 4, delta_cmd: 0.05}}}}
  plant: {{fmu: "{plant}", parameters: {{vx: 15.0}}}}
  car: {{fmu: "{car}", parameters: {{u: 0.3, theta: 0.02}}}}
connections:
  - {{from: actuator.delta, to: plant.delta, scale: 0.9, offset: 0.001}}
record: [actuator.delta, plant.y, plant.psi, plant.psidot, plant.Y, car.v, car.x, car.a]
"""


@pytest.fixture(scope="session")
def chain(cross_build):
    _, fmus = cross_build
    text = CHAIN.format(actuator=fmus["StepperActuator"], plant=fmus["BicycleLateral"], car=fmus["VehicleLongitudinal"])
    reference = run_system(build_system(parse_run_text(text, "chain.yaml")))
    assert reference.ok, reference.error
    return text, reference.frame


@pytest.mark.parametrize("platform, emulator, package", [
    ("native", None, None),
    ("aarch64-linux", "qemu-aarch64", "qemu-user libc6:arm64"),
    ("x86_64-windows", "wine", "wine"),
])
def test_the_c_host_runs_the_plants_on_each_platform_as_cosim_does(cross_build, chain, platform, emulator, package):
    from cosim.export.host_run import run_in_host

    if emulator:
        require_program(emulator, package)
    text, reference = chain
    result = run_in_host(build_system(parse_run_text(text, "chain.yaml")), platform, build_dir=cross_build[0])
    assert list(result.columns) == list(reference.columns) and len(result) == len(reference) == 301
    assert (result["time"].to_numpy() == reference["time"].to_numpy()).all()
    assert np.ptp(reference["plant.Y"]) > 0.1 and np.ptp(reference["car.v"]) > 0.05  # things move
    for column in reference.columns[1:]:
        ours, host = reference[column].to_numpy(), result[column].to_numpy()
        if platform == "native":
            np.testing.assert_array_equal(host, ours, err_msg=column)  # the same binary, the same master
        else:
            error = np.abs(host - ours) / np.maximum(1.0, np.abs(ours))
            assert error.max() <= 1e-12, (platform, column, float(error.max()))


def test_the_c_host_refuses_what_it_cannot_run_by_name(built_fmus, zoo_fmus):
    from cosim.export.host_run import HostRunError, write_plan

    fmi3 = f"time: {{stop: 1, step: 0.1}}\nparticipants:\n  car: {{fmu: \"{built_fmus['VehicleLongitudinal-fmi3']}\"}}\n"
    with pytest.raises(HostRunError, match=r"participant 'car': the C host runs FMI 2.0 FMUs, this one is FMI 3.0"):
        write_plan(build_system(parse_run_text(fmi3, "fmi3.yaml")), Path("/nonexistent"))
    source = (f"time: {{stop: 1, step: 0.1}}\nparticipants:\n  s: {{source: {{u: {{profile: constant, value: 1}}}}}}\n"
              f"  car: {{fmu: \"{built_fmus['VehicleLongitudinal']}\"}}\nconnections:\n  - {{from: s.u, to: car.u}}\n")
    with pytest.raises(HostRunError, match=r"participant 's': the C host runs FMU Co-Simulation participants only"):
        write_plan(build_system(parse_run_text(source, "source.yaml")), Path("/nonexistent"))


def test_the_c_host_reports_a_failing_fmu_with_the_call_and_time(built_fmus, tmp_path):
    """A plan the host checks itself (no Python in the host process): an unknown FMU name."""
    from cosim.fmubuild.host import build_host
    from cosim.fmubuild.platforms import native_platform

    host = build_host(native_platform(), ROOT / "fmus", tmp_path)
    plan = tmp_path / "plan.txt"
    plan.write_text("time 0 1000000000 100000000\nreal nowhere 1 0.5\n")
    done = subprocess.run([str(host), str(plan), str(tmp_path / "out.csv")], capture_output=True, text=True)
    assert done.returncode == 1
    assert "plan line 2: no FMU named 'nowhere'" in done.stderr


def test_export_ssp_warns_of_an_fmu_built_for_one_platform_only(cross_build, built_fmus, tmp_path):
    from cosim.export.ssp import export_ssp

    for fmu, warned in ((built_fmus["VehicleLongitudinal"], True), (cross_build[1]["VehicleLongitudinal"], False)):
        run_file = tmp_path / "car.yaml"
        run_file.write_text(f"time: {{stop: 1, step: 0.1}}\nparticipants:\n  car: {{fmu: \"{fmu}\"}}\n")
        report = export_ssp(run_file, tmp_path / "car.ssp")
        message = ("VehicleLongitudinal.fmu has binaries for linux64 only; partners on other platforms must "
                   "compile its sources (for cosim's plants: cosim build-fmus --platforms all)")
        assert (message in report.warnings) == warned, report.warnings




def test_a_cross_build_says_what_it_builds_in_a_log(tmp_path):
    """Issue 25 item 13: ``build-fmus --platforms`` (and every export, which builds the same way)
    prints a line as each FMU and each platform's compile starts and ends, plain lines in a log:
    a real process whose stderr is a pipe, one platform beside this machine's."""
    require_module("ziglang", "cross-compiling the FMUs")
    require_module("lief", "checking the cross-built binaries")
    import os

    done = run("build-fmus", "VehicleLongitudinal", "--platforms", "native,aarch64-linux", timeout=900,
               build_dir=tmp_path / "build", env={**os.environ, "COSIM_PROGRESS_INTERVAL": "2"})
    assert done.returncode == 0, done.stderr
    lines = done.stderr.splitlines()
    for fmu in ("VehicleLongitudinal.fmu", "VehicleLongitudinal-fmi3.fmu"):
        said = [line for line in lines if line.startswith(f"cosim build-fmus: {fmu}: ")]
        assert said[0] == f"cosim build-fmus: {fmu}: building for x86_64-linux, aarch64-linux", said
        steps = [line.split(": ", 2)[2].split(" compiled in ")[0].split(" in ")[0] for line in said
                 if "still working" not in line]
        assert steps == ["building for x86_64-linux, aarch64-linux", "compiling for x86_64-linux", "x86_64-linux",
                         "compiling for aarch64-linux", "aarch64-linux", "built"], said
    assert "\r" not in done.stderr and "\x1b" not in done.stderr  # a log: no bar redrawn
    assert (tmp_path / "build" / "VehicleLongitudinal.fmu").is_file()
    again = run("build-fmus", "VehicleLongitudinal", "--platforms", "native,aarch64-linux", timeout=300,
                build_dir=tmp_path / "build")
    assert again.returncode == 0 and again.stderr == ""  # up to date: nothing to say
    native = run("build-fmus", "VehicleLongitudinal", "--force", timeout=300, build_dir=tmp_path / "native")
    assert native.returncode == 0 and native.stderr == ""  # about a second an FMU: listed on stdout when done
    assert "VehicleLongitudinal.fmu  (built)" in native.stdout
