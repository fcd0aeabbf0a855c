"""Run-file problems that involve real FMUs, unsafe archives, plant swapping and the CLI."""

import json
import textwrap
import zipfile

import pandas as pd
import pytest

from cosim.cli import main
from cosim.errors import ConfigError, UnsafeArchiveError
from cosim.participants.fmu_archive import MAX_COMPRESSION_RATIO, MAX_UNPACKED_BYTES, safe_extract
from cosim.scenario import parse_run_text
from cosim.system import build_system


def run_file(fmu, extra_params="", role="role: longitudinal_plant", theta_unit="rad"):
    return textwrap.dedent(f"""\
        time: {{start: 0, stop: 2, step: 0.1}}
        participants:
          plant:
            fmu: "{fmu}"
            {role}
            parameters: {{v0: 10.0{extra_params}}}
          ctrl: {{controller: pi_speed}}
          road:
            source:
              theta: {{profile: constant, value: 0.0, unit: {theta_unit}}}
              s: {{profile: constant, value: 0.1, unit: "1"}}
              v_ref: {{profile: constant, value: 12.0, unit: m/s}}
        connections:
          - {{from: plant.v, to: ctrl.v}}
          - {{from: road.v_ref, to: ctrl.v_ref}}
          - {{from: road.theta, to: ctrl.theta}}
          - {{from: ctrl.u, to: plant.u}}
          - {{from: road.theta, to: plant.theta}}
          - {{from: road.s, to: plant.s}}
        """)


def problems(text, file="x.yaml"):
    with pytest.raises(ConfigError) as info:
        build_system(parse_run_text(text, file))
    return [str(p) for p in info.value.problems]


def test_a_good_run_file_with_the_real_fmu(built_fmus):
    system = build_system(parse_run_text(run_file(built_fmus["VehicleLongitudinal"]), "x.yaml"))
    assert system.fmus["plant"].fmi_version == 2 and system.fmus["plant"].token


def test_missing_fmu_file(tmp_path):
    found = problems(run_file(tmp_path / "nope.fmu"))
    assert any("x.yaml:4 participants.plant.fmu: FMU file not found:" in p for p in found), found


def test_a_file_that_is_not_an_fmu(tmp_path):
    fake = tmp_path / "fake.fmu"
    fake.write_text("this is not a zip archive")
    found = problems(run_file(fake))
    assert any("participants.plant.fmu: not an FMU (not a zip archive)" in p for p in found), found
    empty_zip = tmp_path / "empty.fmu"
    with zipfile.ZipFile(empty_zip, "w") as z:
        z.writestr("readme.txt", "hello")
    found = problems(run_file(empty_zip))
    assert any("no modelDescription.xml" in p for p in found), found


def test_fmu_whose_zip_escapes_its_folder_is_refused_before_writing(built_fmus, tmp_path):
    evil = tmp_path / "evil.fmu"
    with zipfile.ZipFile(built_fmus["VehicleLongitudinal"]) as src, zipfile.ZipFile(evil, "w") as dst:
        for item in src.infolist():
            dst.writestr(item, src.read(item))
        dst.writestr("../../escaped.txt", "gotcha")
    target = tmp_path / "deep" / "unpack"
    with pytest.raises(UnsafeArchiveError, match=r"entry '\.\./\.\./escaped.txt' contains '\.\.'"):
        safe_extract(evil, target)
    assert not (tmp_path / "escaped.txt").exists() and not target.exists()
    # The run's checks (and so cosim check) refuse the archive before anything runs: nothing
    # escapes, no results folder is made.
    run = str(write(tmp_path / "evil.yaml", run_file(evil)))
    for command in (["check", run], ["run", run, "--out", str(tmp_path / "out"), "-q"]):
        assert main(command) == 1 and not (tmp_path / "escaped.txt").exists()
    assert not (tmp_path / "out").exists()


def test_zip_bombs_are_refused_before_writing(built_fmus, tmp_path):
    # A real FMU plus 2 MiB of zeros (deflated 1023:1). The size limit is passed low, so the
    # test writes kilobytes, not gigabytes.
    bomb = tmp_path / "bomb.fmu"
    with zipfile.ZipFile(built_fmus["VehicleLongitudinal"]) as src, \
            zipfile.ZipFile(bomb, "w", zipfile.ZIP_DEFLATED) as dst:
        for item in src.infolist():
            dst.writestr(item, src.read(item))
        dst.writestr("resources/zeros.bin", bytes(2 * 1024 * 1024))
    with zipfile.ZipFile(bomb) as archive:
        total = sum(i.file_size for i in archive.infolist())
    target = tmp_path / "unpack"
    assert MAX_COMPRESSION_RATIO == 1000 and MAX_UNPACKED_BYTES == 4 * 1024**3
    with pytest.raises(UnsafeArchiveError, match=r"entry 'resources/zeros.bin' is compressed 10\d\d:1 .* more than 1000:1"):
        safe_extract(bomb, target)
    with pytest.raises(UnsafeArchiveError, match=rf"unpacks to more than {total - 1} bytes \(at entry 'resources/zeros.bin'"):
        safe_extract(bomb, target, max_bytes=total - 1, max_ratio=2000)
    assert not target.exists()
    assert (safe_extract(bomb, target, max_bytes=total, max_ratio=2000) / "resources" / "zeros.bin").stat().st_size == 2 * 1024 * 1024


def write(path, text):
    path.write_text(text)
    return path


def test_unknown_parameter_has_did_you_mean(built_fmus):
    found = problems(run_file(built_fmus["VehicleLongitudinal"], ", mass: 1800"))
    assert any("x.yaml:6 participants.plant.parameters.mass: VehicleLongitudinal.fmu has no variable "
               "'mass' (did you mean 'm': Vehicle mass?)" in p for p in found), found  # by the description
    found = problems(run_file(built_fmus["VehicleLongitudinal"], ", Cdd: 0.3"))
    assert any("has no variable 'Cdd' (did you mean 'Cd'?)" in p for p in found), found  # by the spelling


def test_parameter_that_is_an_output_or_of_wrong_type(built_fmus):
    found = problems(run_file(built_fmus["VehicleLongitudinal"], ", v: 3.0, m: heavy"))
    # the FMI rule that forbids it: an output with initial 'calculated' (FMI 2.0 section 2.2.7)
    assert any("parameters.v: VehicleLongitudinal.fmu: 'v' cannot be set: it has causality 'output', "
               "variability 'continuous' and initial 'calculated'; FMI 2.0 lets a variable be set" in p
               for p in found), found
    assert any("parameters.m: VehicleLongitudinal.fmu: 'm' is Float64; expected a number, got 'heavy'" in p
               for p in found), found


def test_integer_parameter_rejects_a_fraction(built_fmus):
    text = textwrap.dedent(f"""\
        time: {{stop: 1, step: 0.1}}
        participants:
          actuator: {{fmu: "{built_fmus['StepperActuator']}", parameters: {{microsteps: 2.5}}}}
        """)
    found = problems(text)
    assert any("'microsteps' is Int32; expected an integer, got 2.5" in p for p in found), found


def test_unit_mismatch_between_source_and_fmu_input(built_fmus):
    found = problems(run_file(built_fmus["VehicleLongitudinal"], theta_unit="deg"))
    assert any("connections[4]: unit mismatch: road.theta is [deg] but plant.theta expects [rad]" in p
               for p in found), found


@pytest.mark.parametrize("suffix", ["", "-fmi3"])
def test_swapping_in_an_fmu_that_lacks_the_role_lists_what_is_missing(built_fmus, suffix):
    found = problems(run_file(built_fmus["BicycleLateral" + suffix], extra_params=", vx: 10.0")
                     .replace("v0: 10.0, ", ""))
    assert any("participants.plant.role: participant 'plant' (BicycleLateral" in p
               and "lacks what role 'longitudinal_plant' requires: inputs u, theta, s; outputs v, x, a" in p
               for p in found), found


def test_cli_run_writes_results_and_metadata(built_fmus, tmp_path):
    path = write(tmp_path / "run.yaml", run_file(built_fmus["VehicleLongitudinal"]))
    assert main(["run", str(path), "--out", str(tmp_path / "out"), "--parquet", "-q",
                 "--set", "plant.m=1800", "--set", "ctrl.kp=0.4"]) == 0
    csv = pd.read_csv(tmp_path / "out" / "results.csv")
    parquet = pd.read_parquet(tmp_path / "out" / "results.parquet")
    assert list(csv.columns)[0] == "time" and "plant.v" in csv.columns and "ctrl.u" in csv.columns
    pd.testing.assert_frame_equal(csv, parquet)
    assert len(csv) == 21 and csv["plant.v"].iloc[-1] > 10.0
    meta = json.loads((tmp_path / "out" / "run.json").read_text())
    assert meta["status"] == "ok" and meta["overrides"] == {"plant": {"m": 1800}, "ctrl": {"kp": 0.4}}
    assert meta["fmus"]["plant"]["sha256"] and meta["fmus"]["plant"]["token"].startswith("{")
    assert meta["controllers"]["ctrl"]["config"]["kp"] == 0.4
    assert meta["versions"]["fmpy"] and meta["wall_time_s"] > 0
    assert main(["plot", str(tmp_path / "out")]) == 0
    assert (tmp_path / "out" / "results.png").stat().st_size > 10_000


def test_cli_exit_codes_and_one_line_reasons(built_fmus, tmp_path, capsys):
    bad = write(tmp_path / "bad.yaml", run_file(built_fmus["VehicleLongitudinal"], ", mass: 1"))
    assert main(["check", str(bad)]) == 1
    err = capsys.readouterr().err
    assert "cosim check: error: 1 problem found" in err and "mass" in err
    assert main(["run", str(bad), "--set", "plnt.m=3"]) == 1
    assert "no participant named 'plnt' (did you mean 'plant'?)" in capsys.readouterr().err
    assert main(["run", str(bad), "--set", "nonsense"]) == 1
    assert "expected participant.parameter=value" in capsys.readouterr().err
    good = write(tmp_path / "good.yaml", run_file(built_fmus["VehicleLongitudinal"]))
    assert main(["check", str(good)]) == 0
    assert "gauss-seidel order: ctrl -> plant -> road" in capsys.readouterr().out
    with pytest.raises(SystemExit) as info:
        main(["run"])
    assert info.value.code == 2


def test_cli_inspect_shows_variables_and_dependencies(built_fmus, capsys):
    assert main(["inspect", str(built_fmus["VehicleLongitudinal-fmi3"])]) == 0
    out = capsys.readouterr().out
    assert "FMI 3.0" in out and "Model Exchange" in out
    line = next(l for l in out.splitlines() if l.strip().startswith("a "))
    assert "output" in line and "m/s2" in line and "u, theta, s" in line


def _two_of_one_name(source, target, old, new):
    """A copy of the FMU ``source`` whose model description renames the variable ``old`` to ``new``,
    which another variable already has (tests/support/ssp_tools.rewrite rewrites the zip entry)."""
    from ssp_tools import rewrite

    md = zipfile.ZipFile(source).read("modelDescription.xml").decode()
    assert f'name="{old}"' in md and f'name="{new}"' in md
    return rewrite(source, target, replace={"modelDescription.xml": md.replace(f'name="{old}"', f'name="{new}"',
                                                                               1).encode()})


@pytest.mark.parametrize("stem, vrs", [("VehicleLongitudinal", (10, 12)), ("VehicleLongitudinal-fmi3", (10, 12))])
def test_two_variables_of_one_name_are_refused_at_load_in_every_command(built_fmus, tmp_path, capsys, stem, vrs):
    """Issue 25 item 24: fmpy's validator only warned, and the run failed on a unit mismatch of the
    variable it happened to keep."""
    import cosim_process

    fmu = _two_of_one_name(built_fmus[stem], tmp_path / "dup.fmu", "a", "v")
    message = (f"invalid modelDescription.xml in {fmu}: the variable name 'v' is declared twice, with value "
               f"references {vrs[0]} (line ")
    path = tmp_path / "run.yaml"
    path.write_text(run_file(fmu))
    for command in (["check", "--static", str(path)], ["check", str(path)], ["inspect", str(fmu)]):
        assert main(command) == 1
        err = capsys.readouterr().err
        assert message in err, err
        assert f"and {vrs[1]} (line " in err and "unit mismatch" not in err and "WARNING" not in err
    result = cosim_process.run("run", str(path), "--out", str(tmp_path / "out"))
    assert result.returncode == 1 and message in result.stderr and "unit mismatch" not in result.stderr
    assert f"{path}:4 participants.plant.fmu: " in result.stderr  # at the line that names the FMU


def test_two_variables_of_one_name_in_an_fmi1_fmu_or_an_ssp_component_too(built_fmus, zoo_fmus, tmp_path, capsys):
    from ssp_tools import rewrite

    fmu = _two_of_one_name(zoo_fmus["ZooTypes-fmi1-cs"], tmp_path / "dup1.fmu", "int_in", "real_in")
    assert main(["inspect", str(fmu)]) == 1
    assert "the variable name 'real_in' is declared twice, with value references 1" in capsys.readouterr().err
    demo = tmp_path / "demo.ssp"
    path = tmp_path / "run.yaml"
    path.write_text(run_file(built_fmus["VehicleLongitudinal"]))
    assert main(["export-ssp", str(path), str(demo)]) == 0
    capsys.readouterr()
    hostile = _two_of_one_name(built_fmus["VehicleLongitudinal"], tmp_path / "dup.fmu", "a", "v")
    bad = rewrite(demo, tmp_path / "bad.ssp", replace={"resources/VehicleLongitudinal.fmu": hostile.read_bytes()})
    assert main(["check", "--static", str(bad)]) == 1
    assert "the variable name 'v' is declared twice" in capsys.readouterr().err
