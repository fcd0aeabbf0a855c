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
