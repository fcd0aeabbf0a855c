"""No temporary folder is left behind (issue 25 item 21), however a command ends short of SIGKILL:
a failed FMU unpack, the run guard's hard stop (``os._exit``), SIGTERM / SIGINT of an export,
SIGTERM of a suite. After SIGKILL the next command removes the folders of the dead process.
Each case in a real ``cosim`` process with ``TMPDIR`` pointed at a folder of the test, counting
the ``cosim-*`` folders left there."""

from __future__ import annotations

import os
import signal
import textwrap
import zipfile
from pathlib import Path

import pytest
from cosim_process import run, start, wait_for
from project import ROOT

from cosim.documents import scratch

DEMO = ROOT / "scenarios" / "demo_pi_speed.yaml"


@pytest.fixture
def tmpdir_env(tmp_path):
    """(the TMPDIR of the test's processes, their environment)"""
    folder = tmp_path / "tmp"
    folder.mkdir()
    return folder, {**os.environ, "TMPDIR": str(folder)}


def _left(folder) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.startswith("cosim-"))


def _hang_run(tmp_path, fmu) -> os.PathLike:
    path = tmp_path / "hang.yaml"
    path.write_text(textwrap.dedent(f"""\
        time: {{start: 0, stop: 2, step: 0.01}}
        participants:
          f: {{fmu: "{fmu}", parameters: {{hang_at: 0.5, u: 1}}}}
        """))
    return path


def test_a_failed_unpack_leaves_no_folder(built_fmus, tmp_path, tmpdir_env):
    tmp, env = tmpdir_env
    broken = tmp_path / "Broken.fmu"
    data = bytearray(built_fmus["VehicleLongitudinal"].read_bytes())
    with zipfile.ZipFile(built_fmus["VehicleLongitudinal"]) as archive:
        binary = next(i for i in archive.infolist() if i.filename.startswith("binaries/"))
    start = binary.header_offset + 30 + len(binary.filename.encode()) + len(binary.extra)
    for offset in range(start + binary.compress_size // 2, start + binary.compress_size // 2 + 64):
        data[offset] ^= 0x5A  # the binary's bytes no longer match their checksum: its extraction fails
    broken.write_bytes(bytes(data))
    run_file = tmp_path / "broken.yaml"
    run_file.write_text(DEMO.read_text().replace("../fmus/build/VehicleLongitudinal.fmu", str(broken)))
    done = run("run", str(run_file), "--out", str(tmp_path / "out"), "-q", env=env)
    assert done.returncode == 1 and "Traceback" not in done.stderr, done.stderr
    assert _left(tmp) == []


def test_the_hard_stop_of_an_ssp_run_leaves_no_folder(test_fmus, tmp_path, tmpdir_env):
    tmp, env = tmpdir_env
    ssp = tmp_path / "hang.ssp"
    done = run("export-ssp", str(_hang_run(tmp_path, test_fmus["Faulty"])), str(ssp), "--platforms", "native",
               env=env)
    assert done.returncode == 0, done.stderr
    done = run("run", str(ssp), "--out", str(tmp_path / "out"), "--timeout", "1", "-q", env=env)
    assert done.returncode == 1 and "timeout" in done.stderr, done.stderr  # ended by the guard's os._exit
    assert _left(tmp) == []


@pytest.mark.parametrize("how", ["SIGTERM", "SIGINT"])
def test_a_killed_export_leaves_no_folder(built_fmus, tmp_path, tmpdir_env, how):
    tmp, env = tmpdir_env
    process = start("export-ssp", str(DEMO), str(tmp_path / "x.ssp"), "--platforms", "native", env=env)
    wait_for(lambda: any(n.startswith("cosim-ssp-export-") for n in _left(tmp)), what="the export's staging")
    process.send_signal(getattr(signal, how))
    _, stderr = process.communicate(timeout=120)
    assert process.returncode in (1, 130, 143) and "Traceback" not in stderr, stderr
    assert _left(tmp) == [] and not (tmp_path / "x.ssp").exists()


def test_a_killed_native_build_leaves_no_folder(built_fmus, tmp_path, tmpdir_env):
    tmp, env = tmpdir_env
    process = start("export-controller", "longitudinal_mpc", str(tmp_path / "x.fmu"), "--platforms", "native",
                    env=env, build_dir=tmp_path / "build")  # an empty build folder: it compiles
    wait_for(lambda: any(n.startswith("cosim-fmu-") for n in _left(tmp)), timeout=120, what="the C build")
    process.send_signal(signal.SIGTERM)
    _, stderr = process.communicate(timeout=120)
    assert process.returncode == 143 and "Traceback" not in stderr, stderr
    assert _left(tmp) == []


def test_a_suite_ended_by_sigterm_leaves_no_folder(test_fmus, tmp_path, tmpdir_env):
    tmp, env = tmpdir_env
    (tmp_path / "base.yaml").write_text(_hang_run(tmp_path, test_fmus["Faulty"]).read_text())
    suite = tmp_path / "suite.yaml"
    suite.write_text("name: s\nbase: base.yaml\ntimeout: 600\nmatrix:\n  u: {parameter: f.u, values: [1, 2]}\n"
                     "criteria:\n  - \"final(f.y) > 0\"\n")
    process = start("validate", str(suite), "--out", str(tmp_path / "out"), "--workers", "2", "-q", env=env)
    # the workers' FMU folders (cosim-f-*) exist once both runs hang in their doStep
    wait_for(lambda: sum(n.startswith("cosim-f-") for n in _left(tmp)) >= 2, timeout=120, what="both runs")
    assert any(n.startswith("cosim-workers-") for n in _left(tmp))
    process.send_signal(signal.SIGTERM)
    process.communicate(timeout=120)
    assert process.returncode == 143
    wait_for(lambda: _left(tmp) == [], timeout=30, what=f"no folder left (left: {_left(tmp)})")


def test_the_folders_of_a_killed_process_go_with_the_next_command(test_fmus, tmp_path, tmpdir_env):
    """SIGKILL runs nothing: the folders stay until the next cosim command sweeps those whose
    maker is dead; a live process's folder and a folder without cosim's marker stay."""
    tmp, env = tmpdir_env
    hang = str(_hang_run(tmp_path, test_fmus["Faulty"]))
    process = start("run", hang, "--out", str(tmp_path / "out"), "-q", env=env)
    wait_for(lambda: any(n.startswith("cosim-f-") for n in _left(tmp)), what="the FMU's folder")
    process.kill()
    process.communicate(timeout=60)
    killed = set(_left(tmp))
    assert killed  # SIGKILL: nothing could remove it
    (tmp / "cosim-not-ours").mkdir()  # no marker: never touched
    alive = start("run", hang, "--out", str(tmp_path / "out2"), "-q", env=env)
    try:
        live = wait_for(lambda: set(_left(tmp)) - killed - {"cosim-not-ours"}, what="the next run's folder")
        assert not killed & set(_left(tmp))  # gone with the next command's first folder
        done = run("run", str(DEMO), "--out", str(tmp_path / "out3"), "-q", env=env)
        assert done.returncode == 0, done.stderr
        assert set(_left(tmp)) == live | {"cosim-not-ours"}  # the live run's folder stays
    finally:
        alive.kill()
        alive.communicate(timeout=60)


def test_the_sweep_leaves_live_and_foreign_folders(tmp_path, monkeypatch):
    monkeypatch.setenv("TMPDIR", str(tmp_path))
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", None)
    mine = scratch.temporary_folder("cosim-test-")  # this process is alive
    foreign = tmp_path / "cosim-foreign"
    foreign.mkdir()
    (foreign / scratch.OWNER_FILE).write_text('{"host": "another-host", "pid": 1}')
    assert scratch.sweep_stale() == [] and mine.is_dir() and foreign.is_dir()
    scratch.remove(mine)
    assert not mine.exists()


def test_the_sweep_takes_only_the_folder_a_dead_maker_made(tmp_path, monkeypatch):
    """The marker names the folder and its maker's start time: a user's copy of a dead process's
    folder (cp -r, to look inside an unpacked FMU) stays; a folder whose maker's pid now belongs to
    a process that started later is the dead maker's and goes."""
    import json
    import shutil
    import socket
    import subprocess
    import tempfile

    monkeypatch.setenv("TMPDIR", str(tmp_path))
    monkeypatch.setattr(tempfile, "tempdir", None)
    ended = subprocess.Popen(["true"])
    ended.wait()  # a pid that no process has any more (a new one would take a while to get it)

    def folder(name: str, pid: int, started) -> Path:
        path = tmp_path / name
        path.mkdir()
        (path / scratch.OWNER_FILE).write_text(json.dumps({"host": socket.gethostname(), "pid": pid,
                                                           "started": started, "folder": str(path)}))
        return path

    dead = folder("cosim-plant-dead", ended.pid, 1)
    copy = tmp_path / "cosim-plant-copy"
    shutil.copytree(dead, copy)
    (copy / "my-notes.txt").write_text("mine")
    reused = folder("cosim-plant-reused", os.getppid(), -1)  # alive, but not the process that made it
    assert sorted(scratch.sweep_stale()) == sorted([dead, reused])
    assert (copy / "my-notes.txt").read_text() == "mine"
