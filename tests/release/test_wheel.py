"""The release check: cosim as a user installs it, outside the repository.

A copy of the checkout's tracked files gets the prebuilt FMUs (``cosim build-fmus --prebuilt``:
every plant and the stepping loop for every platform, zig), ``python -m build`` makes the sdist
and the wheel from it (the wheel from the sdist, as PyPI users get it), or a release job's dist
folder is given (``$COSIM_RELEASE_DIST``); the wheel is installed into a fresh venv in a temporary
folder, and the commands a new user types first run there in an empty folder with their own
cache folder: with the machine's C compiler, and without one.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tarfile
import zipfile
from pathlib import Path

import pytest
from project import ROOT, require_module

PLANTS = ("BicycleLateral", "BicycleNonlinear", "StepperActuator", "VehicleLongitudinal", "VehicleLongitudinalWheel")
PLATFORMS = ("x86_64-linux", "aarch64-linux", "x86_64-windows", "x86_64-darwin", "aarch64-darwin")


def _run(command: list[str], cwd: Path, env: dict | None = None, timeout: float = 1200) -> subprocess.CompletedProcess:
    return subprocess.run(command, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)


def _ok(done: subprocess.CompletedProcess) -> subprocess.CompletedProcess:
    assert done.returncode == 0, f"{done.args}: exit {done.returncode}\n{done.stdout[-3000:]}\n{done.stderr[-3000:]}"
    return done


def _built(root: Path, clean: dict) -> Path:
    """A copy of the checkout's files, with the prebuilt FMUs made by its own cosim (its fmus/ is
    the source), built into sdist and wheel (the wheel from the sdist) in ``root/dist``."""
    require_module("build", "building the sdist and the wheel")
    require_module("ziglang", "the prebuilt FMUs of every platform")
    tree = root / "src"
    files = _ok(_run(["git", "ls-files", "--cached", "--others", "--exclude-standard", "-z"], ROOT)).stdout
    for name in filter(None, files.split("\0")):
        if (ROOT / name).is_file():
            (tree / name).parent.mkdir(parents=True, exist_ok=True)
            (tree / name).write_bytes((ROOT / name).read_bytes())
    _ok(_run([sys.executable, "-c", "import sys; from cosim.cli import main; sys.exit(main(sys.argv[1:]))",
              "build-fmus", "--prebuilt"], tree, dict(clean, PYTHONPATH=str(tree))))
    _ok(_run([sys.executable, "-m", "build", "--outdir", str(root / "dist"), str(tree)], root, clean))
    return root / "dist"


@pytest.fixture(scope="module")
def release(tmp_path_factory):
    """The release's sdist and wheel: ``$COSIM_RELEASE_DIST`` (the folder a release job built, so
    that what is checked is what is published), else built here from a copy of the checkout."""
    root = tmp_path_factory.mktemp("release")
    clean = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "COSIM_CACHE")}
    given = os.environ.get("COSIM_RELEASE_DIST")
    dist = Path(given).resolve() if given else _built(root, clean)
    wheel = next(dist.glob("cosim_fmu-*.whl"))
    sdist = next(dist.glob("cosim_fmu-*.tar.gz"))
    venv = root / "venv"
    _ok(_run([sys.executable, "-m", "venv", str(venv)], root, clean))
    _ok(_run([str(venv / "bin" / "python"), "-m", "pip", "install", "-q", str(wheel)], root, clean))
    env = dict(clean, PATH=f"{venv / 'bin'}{os.pathsep}{clean.get('PATH', '')}", COSIM_CACHE=str(root / "cache"),
               MPLBACKEND="Agg")
    return {"root": root, "wheel": wheel, "sdist": sdist, "venv": venv, "env": env}


def test_the_wheel_and_the_sdist_carry_sources_examples_licence_and_prebuilt_fmus(release):
    names = set(zipfile.ZipFile(release["wheel"]).namelist())
    data = "cosim/_data/"
    for required in ("LICENSE", "fmus/framework/fmu_core.c", "fmus/loop/cosim_loop.c", "fmus/host/cosim_host.c",
                     "fmus/zoo/ZooTypes/model.yaml", "fmus/controllers/LongitudinalMPC/model.c",
                     "scenarios/demo_pi_speed.yaml", "scenarios/paper1_road.csv", "scenarios/validate_lateral.yaml",
                     "modelica/CosimPlants/package.mo", "fmus/prebuilt/SOURCES.sha256"):
        assert data + required in names, required
    for plant in PLANTS:
        assert {f"{data}fmus/{plant}/model.c", f"{data}fmus/prebuilt/{plant}.fmu",
                f"{data}fmus/prebuilt/{plant}-fmi3.fmu"} <= names, plant
    loops = {n.split("/")[-2] for n in names if n.startswith(f"{data}fmus/prebuilt/loop/") and "cosim_loop" in n
             and not n.endswith(".input-hash")}
    assert loops == set(PLATFORMS)
    assert not [n for n in names if "/build/" in n or n.endswith(".pyc")]
    with zipfile.ZipFile(release["wheel"]) as archive:
        prebuilt = archive.read(f"{data}fmus/prebuilt/VehicleLongitudinal-fmi3.fmu")
    folders = {n.split("/")[1] for n in zipfile.ZipFile(__import__("io").BytesIO(prebuilt)).namelist()
               if n.startswith("binaries/")}
    assert folders == set(PLATFORMS)
    with tarfile.open(release["sdist"]) as sdist:
        members = {m.name.split("/", 1)[1] for m in sdist.getmembers() if "/" in m.name}
    assert {"LICENSE", "README.md", "fmus/framework/fmu_core.c", "fmus/prebuilt/VehicleLongitudinal.fmu",
            "scenarios/demo_pi_speed.yaml"} <= members


def test_a_user_runs_the_examples_a_suite_and_a_builtin_fmu_from_an_empty_folder(release, tmp_path):
    env = dict(release["env"], COSIM_CACHE=str(tmp_path / "cache"))
    user = tmp_path / "user"
    user.mkdir()
    assert _ok(_run(["cosim", "--version"], user, env)).stdout.strip() == "cosim 0.2.0"
    _ok(_run(["cosim", "examples", "ex"], user, env))
    built = _ok(_run(["cosim", "build-fmus"], user, env)).stdout
    assert str(tmp_path / "cache" / "fmus" / "VehicleLongitudinal.fmu") in built, built
    _ok(_run(["cosim", "run", "ex/demo_pi_speed.yaml", "--out", "out/demo", "--plot"], user, env))
    meta = json.loads((user / "out" / "demo" / "run.json").read_text())
    assert meta["status"] == "ok" and (user / "out" / "demo" / "results.png").stat().st_size > 20_000
    assert meta["fmus"]["plant"]["path"] == str(tmp_path / "cache" / "fmus" / "VehicleLongitudinal.fmu")
    assert meta["loop"]["engine"] == "compiled"  # the stepping loop build-fmus compiled

    elsewhere = tmp_path / "elsewhere" / "deep"
    elsewhere.mkdir(parents=True)
    (elsewhere / "mine.yaml").write_text(
        "kind: run\ntime: {start: 0.0, stop: 5.0, step: 0.1}\n"
        "participants:\n  car: {fmu: 'builtin:VehicleLongitudinal-fmi3', parameters: {v0: 12.0}}\n"
        "record: [car.v]\n")
    _ok(_run(["cosim", "run", "mine.yaml", "--out", "o", "-q"], elsewhere, env))
    (elsewhere / "typo.yaml").write_text((elsewhere / "mine.yaml").read_text().replace("Longitudinal-", "Longitudnal-"))
    failed = _run(["cosim", "run", "typo.yaml", "-q"], elsewhere, env)
    assert failed.returncode == 1
    assert "no built-in FMU named 'VehicleLongitudnal-fmi3' (did you mean 'VehicleLongitudinal-fmi3'?)" in failed.stderr
    assert "BicycleLateral, BicycleNonlinear, StepperActuator" in failed.stderr

    (user / "two.yaml").write_text(
        "kind: suite\nname: two\nbase: ex/demo_pi_speed.yaml\n"
        "matrix:\n  - mass: {parameter: plant.m, values: [1200.0, 1800.0]}\n"
        "criteria:\n  - {name: tracks, expr: 'rms(plant.v - road.v_ref) < 3.0', after: 10.0}\n")
    _ok(_run(["cosim", "validate", "two.yaml", "--out", "out/two"], user, env))
    junit = (user / "out" / "two" / "junit.xml").read_text()
    assert '<testsuites name="two" tests="2" failures="0" errors="0"' in junit, junit

    fmu = user / "pi.fmu"
    _ok(_run(["cosim", "export-controller", "pi_speed", str(fmu), "--python"], user, env))
    with zipfile.ZipFile(fmu) as archive:
        assert "pip install cosim-fmu" in archive.read("modelDescription.xml").decode()
        assert {"documentation/licenses/LICENSE.txt", "documentation/licenses/pythonfmu-LICENSE.txt"} <= set(
            archive.namelist())


def test_without_a_c_compiler_the_prebuilt_fmus_run(release, tmp_path):
    """A user with no compiler (most Windows users; here CC names none): the run takes the wheel's
    prebuilt FMUs and stepping loop; building from the sources says what it needs."""
    env = dict(release["env"], COSIM_CACHE=str(tmp_path / "cache"), CC=str(tmp_path / "no-such-cc"))
    user = tmp_path / "user"
    user.mkdir()
    _ok(_run(["cosim", "examples", "ex"], user, env))
    _ok(_run(["cosim", "run", "ex/paper2_lane_change_1ms.yaml", "--out", "out/lane", "-q"], user, env))
    meta = json.loads((user / "out" / "lane" / "run.json").read_text())
    assert meta["status"] == "ok" and meta["loop"]["engine"] == "compiled"  # the prebuilt loop
    assert meta["fmus"]["plant"]["path"].endswith("site-packages/cosim/_data/fmus/prebuilt/BicycleLateral.fmu")
    assert meta["fmus"]["actuator"]["path"].endswith("/prebuilt/StepperActuator.fmu")
    assert not (tmp_path / "cache" / "fmus" / "BicycleLateral.fmu").exists()
    failed = _run(["cosim", "build-fmus", "VehicleLongitudinal"], user, env)
    assert failed.returncode == 1 and "no C compiler found" in failed.stderr, failed.stderr


def test_a_wheel_without_prebuilt_fmus_builds_a_plant_on_first_use(release, tmp_path):
    """As from a wheel built without ``--prebuilt`` (here: the installed wheel's prebuilt stamp moved
    aside, so its prebuilt FMUs do not count): the first run naming a plant builds it into the
    user's cache, saying so once; the next run uses it."""
    site = next((release["venv"] / "lib").glob("python3*/site-packages"))
    stamp = site / "cosim" / "_data" / "fmus" / "prebuilt" / "SOURCES.sha256"
    env = dict(release["env"], COSIM_CACHE=str(tmp_path / "cache"))
    (tmp_path / "mine.yaml").write_text(
        "kind: run\ntime: {start: 0.0, stop: 2.0, step: 0.1}\n"
        "participants:\n  car: {fmu: 'builtin:VehicleLongitudinal', parameters: {v0: 12.0}}\nrecord: [car.v]\n")
    aside = stamp.with_name("SOURCES.sha256.aside")
    stamp.rename(aside)
    try:
        first = _ok(_run(["cosim", "run", "mine.yaml", "--out", "a", "-q"], tmp_path, env))
        built = tmp_path / "cache" / "fmus" / "VehicleLongitudinal.fmu"
        assert f"cosim: building VehicleLongitudinal from cosim's sources into {built.parent} (first use)" \
            in first.stderr, first.stderr
        second = _ok(_run(["cosim", "run", "mine.yaml", "--out", "b", "-q"], tmp_path, env))
        assert "building" not in second.stderr
        assert json.loads((tmp_path / "b" / "run.json").read_text())["fmus"]["car"]["path"] == str(built)
    finally:
        aside.rename(stamp)
