"""Nothing is written through a symbolic link inside an output folder (issue 25 item 8).

A link planted in a results folder where cosim writes (``OUT/.cosim.lock -> ~/notes``, a dangling
``OUT/results.csv -> /tmp/x``, ``OUT/runs -> /elsewhere``) is refused with one line naming it,
in a real ``cosim`` process: a target file keeps its bytes, a dangling link creates nothing, a
linked folder receives nothing. The results folder itself may be a link (the user chose it).
"""

from __future__ import annotations

import os
import textwrap
from pathlib import Path

import pytest
from cosim_process import run
from pi_suite import base_run
from project import ROOT

from cosim.documents.outputs import make_folder, open_new, replacing
from cosim.errors import LinkedOutputError
from cosim.runner import RUN_FILES
from cosim.validate import REPORT_FILES

DEMO = ROOT / "scenarios" / "demo_pi_speed.yaml"
PRECIOUS = "precious, not cosim's\n"


class Outside:
    """A folder outside the output folder: a file that must keep its bytes, a name that must stay
    absent and a folder that must stay empty."""

    def __init__(self, tmp_path: Path):
        self.root = tmp_path / "outside"
        self.root.mkdir()
        self.victim = self.root / "victim.txt"
        self.victim.write_text(PRECIOUS)
        self.absent = self.root / "absent"
        self.folder = self.root / "folder"
        self.folder.mkdir()

    def plant(self, link: Path, kind: str) -> Path:
        """A link at ``link`` to the victim file ("file"), to nothing ("dangling") or to the folder."""
        link.parent.mkdir(parents=True, exist_ok=True)
        link.symlink_to({"file": self.victim, "dangling": self.absent, "folder": self.folder}[kind])
        return link

    def untouched(self) -> bool:
        return (self.victim.read_text() == PRECIOUS and not os.path.lexists(self.absent)
                and list(self.folder.iterdir()) == [] and sorted(p.name for p in self.root.iterdir())
                == ["folder", "victim.txt"])


def _refused(done, link: Path) -> bool:
    line = f"cannot write {link}: it is a symbolic link"
    return (done.returncode == 1 and line in done.stderr and "Traceback" not in done.stderr
            and done.stderr.count("\n") == 1)


@pytest.mark.parametrize("kind", ["file", "dangling"])
@pytest.mark.parametrize("name", [".cosim.lock", *RUN_FILES])
def test_a_run_writes_nothing_through_a_link_in_its_folder(built_fmus, tmp_path, name, kind):
    outside, out = Outside(tmp_path), tmp_path / "out"
    link = outside.plant(out / name, kind)
    done = run("run", str(DEMO), "--out", str(out), "--parquet", "-q")
    assert _refused(done, link), done.stderr
    assert outside.untouched() and link.is_symlink()
    assert not (out / "results.csv").is_file() or name == "results.csv"  # refused before anything is written


@pytest.mark.parametrize("name", [".cosim.lock", "results.csv", "run.json", "results.png"])
def test_a_hard_link_in_the_results_folder_keeps_the_other_file(built_fmus, tmp_path, name):
    """A hard link (``cp -al`` snapshots, ``rsync --link-dest``) is one file under two names:
    truncating it in place would change the file under its other name. A file cosim opens in place
    (the lock, the figure) refuses it; the results and run.json are new files (the old name is
    removed, or a temporary file renamed over it), never written through."""
    outside, out = Outside(tmp_path), tmp_path / "out"
    out.mkdir()
    os.link(outside.victim, out / name)
    done = run("run", str(DEMO), "--out", str(out), "--plot", "-q")
    if name in (".cosim.lock", "results.png"):
        assert done.returncode == 1 and f"cannot write {out / name}: it is one of 2 names of one file" in done.stderr
    else:
        assert done.returncode == 0, done.stderr
    assert outside.victim.read_text() == PRECIOUS


@pytest.mark.parametrize("kind", ["file", "dangling"])
def test_the_plot_of_a_run_is_not_written_through_a_link(built_fmus, tmp_path, kind):
    outside, out = Outside(tmp_path), tmp_path / "out"
    link = outside.plant(out / "results.png", kind)
    done = run("run", str(DEMO), "--out", str(out), "--plot", "-q")
    assert _refused(done, link), done.stderr
    assert outside.untouched() and not (out / "results.csv").exists()  # refused before the run
    link.unlink()
    assert run("run", str(DEMO), "--out", str(out), "-q").returncode == 0
    outside.plant(link, kind)
    done = run("plot", str(out))  # the same figure, written later
    assert _refused(done, link), done.stderr
    assert outside.untouched()


def test_a_linked_parts_folder_receives_no_part(built_fmus, tmp_path):
    outside, out = Outside(tmp_path), tmp_path / "out"
    link = outside.plant(out / "results.parquet.parts", "folder")
    (outside.folder / "part-000000.parquet").write_text(PRECIOUS)  # not cosim's to remove either
    done = run("run", str(DEMO), "--out", str(out), "--parquet", "-q")
    assert _refused(done, link), done.stderr
    assert [p.name for p in outside.folder.iterdir()] == ["part-000000.parquet"]
    assert (outside.folder / "part-000000.parquet").read_text() == PRECIOUS


def test_the_results_folder_itself_may_be_a_link(built_fmus, tmp_path):
    real = tmp_path / "real"
    real.mkdir()
    (tmp_path / "out").symlink_to(real)
    done = run("run", str(DEMO), "--out", str(tmp_path / "out"), "-q")
    assert done.returncode == 0, done.stderr
    assert (real / "results.csv").is_file() and (real / "run.json").is_file()


def _one_run_suite(tmp_path, fmu) -> Path:
    base_run(tmp_path, fmu, stop=5.0)
    suite = tmp_path / "suite.yaml"
    suite.write_text(textwrap.dedent("""\
        name: t
        base: base.yaml
        matrix:
          mass: {parameter: plant.m, values: [1500]}
        criteria:
          - {name: bounded, expr: "max(abs(ctrl.u)) <= 30.0"}
        """))
    return suite


@pytest.mark.parametrize("name, kind", [(".cosim.lock", "file"), *((n, "dangling") for n in REPORT_FILES),
                                        ("junit.xml", "file"), ("runs", "folder"), ("runs", "dangling")])
def test_a_suite_writes_nothing_through_a_link_in_its_folder(built_fmus, tmp_path, name, kind):
    suite = _one_run_suite(tmp_path, built_fmus["VehicleLongitudinal"])
    outside, out = Outside(tmp_path), tmp_path / "out"
    link = outside.plant(out / name, kind)
    done = run("validate", str(suite), "--out", str(out), "-q", "--workers", "0")
    assert _refused(done, link), done.stderr
    assert outside.untouched()


@pytest.mark.parametrize("name, kind", [("runs", "folder"), ("baseline.json", "file")])
def test_a_saved_baseline_writes_nothing_through_a_link(built_fmus, tmp_path, name, kind):
    suite = _one_run_suite(tmp_path, built_fmus["VehicleLongitudinal"])
    outside, baseline = Outside(tmp_path), tmp_path / "baseline"
    link = outside.plant(baseline / name, kind)
    done = run("validate", str(suite), "--out", str(tmp_path / "out"), "-q", "--workers", "0",
               "--save-baseline", str(baseline))
    assert _refused(done, link), done.stderr
    assert outside.untouched()


@pytest.mark.parametrize("name, kind", [("metrics.csv", "file"), ("comparison.png", "dangling"),
                                        ("fixed", "folder"), ("fixed", "dangling")])
def test_a_comparison_writes_nothing_through_a_link(built_fmus, tmp_path, name, kind):
    comparison = tmp_path / "compare.yaml"
    comparison.write_text(textwrap.dedent(f"""\
        kind: comparison
        name: c
        figure: longitudinal
        reference: fixed
        runs:
          fixed: {{run: {ROOT / "scenarios" / "paper1_fixed.yaml"}}}
        """))
    outside, out = Outside(tmp_path), tmp_path / "out"
    link = outside.plant(out / name, kind)
    done = run("compare", str(comparison), "--out", str(out), "-q")
    assert _refused(done, link), done.stderr
    assert outside.untouched()


def test_diff_writes_its_overlay_through_no_link(built_fmus, tmp_path):
    first, second = tmp_path / "a", tmp_path / "b"
    assert run("run", str(DEMO), "--out", str(first), "-q").returncode == 0
    assert run("run", str(DEMO), "--out", str(second), "-q", "--set", "ctrl.kp=0.3").returncode == 0
    outside = Outside(tmp_path)
    link = outside.plant(tmp_path / "overlay.png", "dangling")
    done = run("diff", str(first), str(second), "--plot", str(link))
    assert "cannot write" in done.stderr and "symbolic link" in done.stderr and "Traceback" not in done.stderr
    assert outside.untouched()
    early = run("diff", str(first), str(tmp_path / "missing"), "--plot", str(link))
    assert "symbolic link" in early.stderr and "missing" not in early.stderr  # before either side is read


# -- the helper itself: every writer goes through it ---------------------------------------------

@pytest.mark.parametrize("kind", ["file", "dangling", "folder"])
def test_the_helpers_refuse_a_link_at_the_name_and_on_the_way(tmp_path, kind):
    outside, out = Outside(tmp_path), tmp_path / "out"
    link = outside.plant(out / "x", kind)
    with pytest.raises(LinkedOutputError, match=r"out/x: it is a symbolic link \(to .*outside"):
        open_new(link)
    with pytest.raises(LinkedOutputError):
        with replacing(link) as stream:
            stream.write("x")
    with pytest.raises(LinkedOutputError, match="out/x: it is a symbolic link"):
        make_folder(out / "x" / "y", inside=out)
    outside.plant(out / "y.tmp", kind)
    with pytest.raises(LinkedOutputError, match=r"out/y\.tmp: it is a symbolic link"):
        with replacing(out / "y") as stream:
            stream.write("x")
    assert outside.untouched() and not (out / "y").exists()


def test_a_folder_or_a_pipe_at_a_files_name_is_one_clear_error(tmp_path):
    from cosim.errors import ResultsWriteError

    (tmp_path / "folder").mkdir()
    with pytest.raises(ResultsWriteError, match="folder: it is a folder, not a file"):
        open_new(tmp_path / "folder")
    os.mkfifo(tmp_path / "pipe")
    with pytest.raises(ResultsWriteError, match="pipe: it is not a regular file"):  # without blocking
        open_new(tmp_path / "pipe")
