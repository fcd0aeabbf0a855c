"""``cosim examples DIR``: the examples copied with built-in FMU names, valid where they land."""

import pytest
from project import SCENARIOS

from cosim.cli import main
from cosim.examples import ExamplesError, rewritten, write_examples


def test_every_example_is_copied_with_builtin_fmus_and_checks_where_it_lands(built_fmus, tmp_path, capsys):
    folder = tmp_path / "ex"
    assert main(["examples", str(folder)]) == 0
    assert f"cosim run {folder / 'demo_pi_speed.yaml'} --plot" in capsys.readouterr().out
    originals = sorted(p.name for p in SCENARIOS.iterdir() if p.suffix in (".yaml", ".csv", ".md"))
    assert sorted(p.name for p in folder.iterdir()) == originals
    for path in folder.glob("*.yaml"):
        text = path.read_text()
        assert "fmus/build" not in text and "scenarios/" not in text, path.name
    demo = (folder / "demo_pi_speed.yaml").read_text()
    assert 'fmu: "builtin:VehicleLongitudinal"   # swap for a higher-fidelity FMU here' in demo
    assert f"cosim run {folder}/demo_pi_speed.yaml" in demo
    assert (folder / "paper1_road.csv").read_bytes() == (SCENARIOS / "paper1_road.csv").read_bytes()
    for name in ("demo_pi_speed.yaml", "paper2_obstacle.yaml", "paper1_compare.yaml", "validate_longitudinal.yaml"):
        assert main(["check", str(folder / name), "--static"]) == 0, name
    assert main(["run", str(folder / "demo_pi_speed.yaml"), "--out", str(tmp_path / "out"), "-q"]) == 0


def test_existing_files_are_kept_unless_forced(tmp_path):
    write_examples(tmp_path / "ex")
    (tmp_path / "ex" / "demo_pi_speed.yaml").write_text("mine")
    with pytest.raises(ExamplesError, match=r"\d+ of the files exist in .*--force"):
        write_examples(tmp_path / "ex")
    assert (tmp_path / "ex" / "demo_pi_speed.yaml").read_text() == "mine"
    write_examples(tmp_path / "ex", force=True)
    assert (tmp_path / "ex" / "demo_pi_speed.yaml").read_text().startswith("# ")
    (tmp_path / "file").write_text("x")
    with pytest.raises(ExamplesError, match="is not a folder"):
        write_examples(tmp_path / "file")


def test_only_cosims_plant_paths_are_rewritten():
    text = ('fmu: ../fmus/build/VehicleLongitudinal-fmi3.fmu\nfmu: "fmus/build/BicycleLateral.fmu"\n'
            'fmu: ../vendor/build/Other.fmu\n# cosim run scenarios/x.yaml; my_scenarios/y.yaml\n')
    assert rewritten(text, "ex") == ('fmu: "builtin:VehicleLongitudinal-fmi3"\nfmu: "builtin:BicycleLateral"\n'
                                     'fmu: ../vendor/build/Other.fmu\n# cosim run ex/x.yaml; my_scenarios/y.yaml\n')


@pytest.mark.parametrize("force", [False, True])
@pytest.mark.parametrize("kind", ["dangling", "file", "folder"])
def test_nothing_is_written_outside_dir_through_a_link_in_it(tmp_path, capsys, kind, force):
    """A link in DIR at an example's name (dangling, to a file or to a folder outside) is refused
    before any file is written, with or without --force; its target stays as it was (issue 25 item 9)."""
    outside = tmp_path / "outside"
    outside.mkdir()
    (outside / "victim.yaml").write_text("precious")
    (outside / "folder").mkdir()
    target = {"dangling": outside / "absent.yaml", "file": outside / "victim.yaml", "folder": outside / "folder"}[kind]
    folder = tmp_path / "ex"
    folder.mkdir()
    link = folder / "demo_pi_speed.yaml"
    link.symlink_to(target)
    assert main(["examples", str(folder), *(["--force"] if force else [])]) == 1
    err = capsys.readouterr().err
    assert f"cosim examples: error: cannot write {link}: it is a symbolic link (to {target})" in err
    assert err.count("\n") == 1
    assert sorted(p.name for p in outside.iterdir()) == ["folder", "victim.yaml"]
    assert (outside / "victim.yaml").read_text() == "precious" and list((outside / "folder").iterdir()) == []
    assert [p.name for p in folder.iterdir()] == ["demo_pi_speed.yaml"]  # nothing written before the refusal


def test_dir_itself_may_be_a_link(tmp_path):
    (tmp_path / "real").mkdir()
    (tmp_path / "ex").symlink_to(tmp_path / "real")
    written = write_examples(tmp_path / "ex")
    assert (tmp_path / "real" / "demo_pi_speed.yaml").is_file() and len(written) > 10
