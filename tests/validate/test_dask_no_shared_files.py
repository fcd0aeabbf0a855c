"""A suite on a Dask cluster whose workers cannot read the client's folder.

The scheduler is a LocalCluster's (no workers of its own); its workers are ``dask worker``
processes started as another Unix user (``nobody``, through ``setpriv``), to whom the client's
folder (pytest's temporary folder, mode 0700, owned by the user running the tests) is closed. The
suite's FMU, its road CSV and its run file must reach them by content, and the results come back
(or go to the suite's ``results_url``).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

import pandas as pd
import pytest
from project import ROOT, require_module

from cosim.validate import run_suite

OTHER_USER = 65534  # nobody


def _can_switch_user() -> str | None:
    if not hasattr(os, "geteuid") or os.geteuid() != 0:
        return "starting workers as another Unix user needs root"
    if shutil.which("setpriv") is None:
        return "setpriv (util-linux) is not installed"
    return None


def _as_other_user(*command: str) -> list[str]:
    return ["setpriv", f"--reuid={OTHER_USER}", f"--regid={OTHER_USER}", "--clear-groups", *command]


def _python_of_other_user(home: Path, env: dict) -> list[str] | None:
    """The command that runs Python code (``+ [code, args...]``) as the other user with this
    environment's packages: the system's interpreter of this version with this environment's
    site-packages added (a pyenv Python under /root is closed to other users), else this one."""
    import site

    packages = site.getsitepackages()[0]
    version = f"{sys.version_info.major}.{sys.version_info.minor}"
    for prefix in ([f"/usr/bin/python{version}", "-c"], [sys.executable, "-c"]):
        boot = f"import site, sys; site.addsitedir({packages!r}); "
        probe = subprocess.run(_as_other_user(*prefix, boot + "import cosim.runner, dask.distributed"),
                               cwd=home, env=env, capture_output=True, text=True)
        if probe.returncode == 0:
            return [*prefix]
    return None


def _environment(home: Path) -> dict:
    """The other user's environment: this environment's packages and the project on its path
    (an editable install's import hook is not inherited by the processes a Dask nanny spawns)."""
    import site

    return {"PATH": os.environ.get("PATH", ""), "HOME": str(home), "TMPDIR": str(home),
            "PYTHONPATH": os.pathsep.join([str(ROOT), site.getsitepackages()[0]])}


def _worker_code() -> str:
    import site

    return (f"import site, sys; site.addsitedir({site.getsitepackages()[0]!r}); "
            f"from distributed.cli.dask_worker import main; sys.argv[0] = 'dask-worker'; main()")


@pytest.fixture
def foreign_workers(tmp_path_factory):
    """(scheduler address, worker home): a LocalCluster scheduler and two workers run as nobody."""
    require_module("dask.distributed", "runs suites on Dask")
    why = _can_switch_user()
    if why:
        if os.environ.get("CI") == "true":
            pytest.fail(f"under CI nothing skips: {why}")
        pytest.skip(why)
    from dask.distributed import Client, LocalCluster

    home = Path(tempfile.mkdtemp(prefix="cosim-foreign-worker-"))
    os.chown(home, OTHER_USER, OTHER_USER)
    cluster = LocalCluster(n_workers=0, processes=True, dashboard_address=None)
    env = _environment(home)
    python = _python_of_other_user(home, env)
    if python is None:
        cluster.close()
        pytest.fail(f"no Python with this environment's packages runs as uid {OTHER_USER}")
    workers = [subprocess.Popen(_as_other_user(*python, _worker_code(), cluster.scheduler_address, "--nthreads", "1", "--nworkers", "1",
                                               "--no-dashboard", "--local-directory", str(home / f"w{i}")),
                                cwd=home, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
               for i in range(2)]
    try:
        with Client(cluster) as client:
            client.wait_for_workers(2, timeout=120)
        yield cluster.scheduler_address, home, env
    finally:
        for worker in workers:
            worker.terminate()
        for worker in workers:
            try:
                worker.wait(20)
            except subprocess.TimeoutExpired:
                worker.kill()
        cluster.close()
        shutil.rmtree(home, ignore_errors=True)


def _suite(folder: Path, fmu: Path) -> Path:
    shutil.copy(fmu, folder / "plant.fmu")
    road = folder / "road.csv"
    road.write_text("time,v_ref,theta\n0,15,0\n2,20,0.01\n20,20,0.01\n")
    (folder / "base.yaml").write_text(textwrap.dedent("""\
        time: {stop: 20.0, step: 0.1}
        participants:
          plant: {fmu: plant.fmu, role: longitudinal_plant, parameters: {v0: 15.0}}
          ctrl: {controller: pi_speed}
          road:
            source:
              v_ref: {profile: csv, file: road.csv, column: v_ref, unit: m/s}
              theta: {profile: csv, file: road.csv, column: theta, unit: rad}
              s: {profile: constant, value: 0.1, unit: "1"}
        connections:
          - {from: plant.v, to: ctrl.v}
          - {from: road.v_ref, to: ctrl.v_ref}
          - {from: road.theta, to: ctrl.theta}
          - {from: ctrl.u, to: plant.u}
          - {from: road.theta, to: plant.theta}
          - {from: road.s, to: plant.s}
        record: [plant.v, road.v_ref, ctrl.u]
        """))
    suite = folder / "suite.yaml"
    suite.write_text(textwrap.dedent("""\
        name: foreign
        base: base.yaml
        matrix:
          mass: {parameter: plant.m, values: [1200, 1500, 1800]}
        criteria:
          - {name: tracks, expr: "final(abs(plant.v - road.v_ref)) < 0.5"}
        """))
    return suite


def test_workers_that_cannot_read_the_client_folder_run_the_suite(built_fmus, tmp_path, foreign_workers):
    address, home, env = foreign_workers
    client_folder = tmp_path / "client"
    client_folder.mkdir(mode=0o700)
    os.chmod(tmp_path, 0o700)
    suite = _suite(client_folder, built_fmus["VehicleLongitudinal"])
    python = _python_of_other_user(home, env)
    probe = subprocess.run(_as_other_user(*python, f"open({str(client_folder / 'plant.fmu')!r}, 'rb')"),
                           cwd=home, env=env, capture_output=True, text=True)
    assert probe.returncode != 0 and "PermissionError" in probe.stderr  # the workers cannot read it
    run_suite(suite, tmp_path / "local", workers=0)
    remote = run_suite(suite, tmp_path / "remote", dask=address)
    assert [v.status for v in remote.verdicts] == ["pass"] * 3, [v.message for v in remote.verdicts]
    for task in remote.suite.runs:
        meta = json.loads((tmp_path / "remote" / "runs" / task.digest / "run.json").read_text())
        fmu = meta["metadata"]["fmus"]["plant"]
        assert "cosim-files-65534" in fmu["path"]  # the worker ran its own copy, found by content hash
        assert fmu["path"].endswith(f"{fmu['sha256']}/plant.fmu")
        a = pd.read_parquet(tmp_path / "local" / "runs" / task.digest / "results.parquet")
        b = pd.read_parquet(tmp_path / "remote" / "runs" / task.digest / "results.parquet")
        pd.testing.assert_frame_equal(a, b, check_exact=True)


def test_results_go_to_the_suites_results_url(built_fmus, tmp_path, foreign_workers):
    address, home, _ = foreign_workers
    shared = Path(tempfile.mkdtemp(prefix="cosim-shared-results-"))
    os.chmod(shared, 0o777)  # the workers write there, the client reads
    try:
        client_folder = tmp_path / "client"
        client_folder.mkdir(mode=0o700)
        suite = _suite(client_folder, built_fmus["VehicleLongitudinal"])
        suite.write_text(suite.read_text() + f"results_url: file://{shared}/suite\n")
        result = run_suite(suite, tmp_path / "out", dask=address)
        assert [v.status for v in result.verdicts] == ["pass"] * 3
        written = sorted((shared / "suite").glob("*.parquet"))
        assert len(written) == 3 and all(p.stat().st_uid == OTHER_USER for p in written)
        frame = pd.read_parquet(written[0])
        assert list(frame.columns) == ["time", "plant.v", "road.v_ref", "ctrl.u"] and len(frame) == 201
    finally:
        shutil.rmtree(shared, ignore_errors=True)


def test_a_results_url_that_is_not_a_url_is_refused(tmp_path, built_fmus):
    from cosim.errors import ConfigError
    from cosim.validate import load_suite

    suite = _suite(tmp_path, built_fmus["VehicleLongitudinal"])
    suite.write_text(suite.read_text() + "results_url: /not/a/url\n")
    with pytest.raises(ConfigError, match="results_url: expected a URL that fsspec opens"):
        load_suite(suite)
