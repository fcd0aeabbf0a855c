"""Where an export writes (issue 25 item 22): the output file a command is given is checked
before anything is built; a folder, a link or a folder at the temporary ``.part`` / ``.tmp`` name
is refused with one line, and nothing is left behind. Real ``cosim`` processes."""

from __future__ import annotations

import os

import pytest
from cosim_process import run
from project import ROOT

DEMO = ROOT / "scenarios" / "demo_pi_speed.yaml"
EXPORTS = {
    "python": ("export-controller", "pi_speed", "--python"),
    "native": ("export-controller", "pi_speed", "--platforms", "native"),
    "ssp": ("export-ssp", str(DEMO), "--platforms", "native"),
}
SUFFIX = {"python": ".fmu", "native": ".fmu", "ssp": ".ssp"}


def _export(kind: str, out):
    command, what, *options = EXPORTS[kind]
    return run(command, what, str(out), *options, timeout=300)


def _one_line(done, text: str) -> bool:
    return done.returncode == 1 and text in done.stderr and "Traceback" not in done.stderr \
        and done.stderr.count("\n") == 1


def _tree(folder):
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


@pytest.mark.parametrize("kind", list(EXPORTS))
def test_an_existing_folder_as_the_output_is_refused_before_writing(built_fmus, tmp_path, kind):
    out = tmp_path / f"dir2{SUFFIX[kind]}"
    out.mkdir()
    (out / "mine.txt").write_text("kept")
    done = _export(kind, out)
    assert _one_line(done, f"cannot write {out}: it is a folder, not a file; give the name of the file"), done.stderr
    assert _tree(tmp_path) == [out.name, f"{out.name}/mine.txt"]  # nothing written inside, nothing beside


@pytest.mark.parametrize("kind", list(EXPORTS))
@pytest.mark.parametrize("link", ["dangling", "file"])
def test_a_link_as_the_output_is_refused_and_its_target_kept(built_fmus, tmp_path, kind, link):
    victim, absent = tmp_path / "victim", tmp_path / "absent"
    victim.write_text("precious")
    out = tmp_path / f"x{SUFFIX[kind]}"
    out.symlink_to(victim if link == "file" else absent)
    done = _export(kind, out)
    assert _one_line(done, f"cannot write {out}: it is a symbolic link"), done.stderr
    assert victim.read_text() == "precious" and not os.path.lexists(absent)


@pytest.mark.parametrize("kind, temporary", [("ssp", ".ssp.part"), ("python", ".fmu.tmp")])
def test_a_folder_at_the_temporary_name_is_one_clear_line(built_fmus, tmp_path, kind, temporary):
    """Before: "....ssp.part: Is a directory" after the whole export was built."""
    out = tmp_path / f"x{SUFFIX[kind]}"
    (tmp_path / f"x{temporary}").mkdir()
    done = _export(kind, out)
    assert _one_line(done, f"cannot write {tmp_path / f'x{temporary}'}: it is a folder, not a file; cosim writes "
                           f"{out.name} there first, then renames it: remove it"), done.stderr
    assert not out.exists()


def test_a_file_on_the_way_to_the_output_is_refused_before_building(built_fmus, tmp_path):
    (tmp_path / "taken").write_text("a file")
    done = _export("native", tmp_path / "taken" / "sub" / "x.fmu")
    assert _one_line(done, f"cannot write {tmp_path / 'taken'}: it is not a folder"), done.stderr


def test_a_missing_parent_is_made_only_when_the_export_succeeds(built_fmus, tmp_path):
    done = run("export-controller", "no_such_controller", str(tmp_path / "new" / "x.fmu"), "--python")
    assert done.returncode == 1 and "Traceback" not in done.stderr
    assert _tree(tmp_path) == []  # the failed export made no folder
    done = _export("python", tmp_path / "new" / "deeper" / "x.fmu")
    assert done.returncode == 0, done.stderr
    assert _tree(tmp_path) == ["new", "new/deeper", "new/deeper/x.fmu"]  # and left no .tmp beside it
