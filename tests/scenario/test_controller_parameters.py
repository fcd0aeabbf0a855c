"""Controller parameters outside their ranges, by every route that sets them (issue 25 items 1, 17, 25).

A run file's ``parameters:``, ``--set``, a suite's matrix and ``export-ssp`` all reach the
controller's config through :func:`controllers.base.make_config`; each refuses NaN, an infinity
the field does not allow and a 401-digit number with one line that names the parameter, the value,
the allowed range and where the value came from (``--set ctrl.u_max``, not the run file's line).
The export routes (``export-controller``, native and ``--python``) are in
tests/export/test_controller_parameters.py.
"""

from __future__ import annotations

import textwrap

import cosim_process
import pytest
from pi_suite import base_run, suite_file
from project import SCENARIOS

from cosim.cli import main

DEMO = SCENARIOS / "demo_pi_speed.yaml"
HUGE = "1" + "0" * 400


def problems_of(capsys, *argv) -> str:
    assert main(list(argv)) == 1
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return err


def test_the_issues_nan_bound_by_set_fails_the_run_naming_set_and_the_range(tmp_path):
    out = tmp_path / "out"
    result = cosim_process.run("run", str(DEMO), "--set", "ctrl.u_max=.nan", "--out", str(out))
    assert result.returncode == 1, result.stdout + result.stderr
    assert ("--set ctrl.u_max: parameter 'u_max' must be a number in (-inf, inf], got nan"
            in result.stderr), result.stderr
    assert "demo_pi_speed.yaml:" not in result.stderr and "Traceback" not in result.stderr
    assert not (out / "results.csv").exists()


@pytest.mark.parametrize("setting, message", [
    ("ctrl.kp=.nan", "--set ctrl.kp: parameter 'kp' must be a finite number >= 0, got nan"),
    ("ctrl.ki=.inf", "--set ctrl.ki: parameter 'ki' must be a finite number >= 0, got inf"),
    ("ctrl.g=-.inf", "--set ctrl.g: parameter 'g' must be a finite number > 0, got -inf"),
    ("ctrl.u_min=.inf", "--set ctrl.u_min: parameter 'u_min' must be a number in [-inf, inf), got inf"),
    ("ctrl.sample_period=0", "--set ctrl.sample_period: parameter 'sample_period' must be a finite number > 0, "
                             "got 0.0"),
    (f"ctrl.kp={HUGE}", "--set: ctrl.kp: cannot read the value '10000000000000000000... (401 characters)': the "
                        "integer 100000... (401 digits) is too large for a number"),  # refused as it is read
    # two parameters that contradict each other: blamed on the one --set gave
    ("ctrl.u_max=-5", "--set ctrl.u_max: u_min (-4.0) must be below u_max (-5.0)"),
])
def test_set_values_outside_the_pi_controllers_ranges_are_refused_by_check_and_run(capsys, tmp_path, setting,
                                                                                  message):
    for command in (["check", "--static", str(DEMO)], ["check", str(DEMO)],
                    ["run", str(DEMO), "--out", str(tmp_path / "out"), "-q"]):
        err = problems_of(capsys, *command, "--set", setting)
        assert message in err and "demo_pi_speed.yaml:" not in err, err


def test_a_run_files_value_is_refused_at_its_line(built_fmus, tmp_path, capsys):
    path = tmp_path / "run.yaml"
    path.write_text(textwrap.dedent(f"""\
        time: {{stop: 1, step: 0.1}}
        participants:
          plant: {{fmu: "{built_fmus['VehicleLongitudinal']}"}}
          ctrl:
            controller: pi_speed
            parameters:
              kp: .nan
              u_max: .nan
        connections:
          - {{from: plant.v, to: ctrl.v}}
          - {{from: ctrl.u, to: plant.u}}
        """))
    err = problems_of(capsys, "check", "--static", str(path))
    assert f"{path}:7 participants.ctrl.parameters.kp: parameter 'kp' must be a finite number >= 0, got nan" in err
    assert (f"{path}:8 participants.ctrl.parameters.u_max: parameter 'u_max' must be a number in (-inf, inf], "
            f"got nan") in err


@pytest.mark.parametrize("scenario, setting, message", [
    ("paper1_adaptive.yaml", "mpc.Ks=.nan", "--set mpc.Ks: parameter 'Ks' must be a number in [0, 1], got nan"),
    ("paper1_adaptive.yaml", "mpc.W=[0.25, 0.25, .nan, 0.25]",
     "--set mpc.W: parameter 'W[2]' must be a number in [0, 1], got nan"),
    ("paper1_adaptive.yaml", f"mpc.input_delay_steps=1{'0' * 30}",
     "--set mpc.input_delay_steps: parameter 'input_delay_steps' must be an integer in [0, 1000], got 100000... "
     "(31 digits)"),
    ("paper1_adaptive.yaml", "mpc.u_max=-1",  # u_initial = 0 then lies outside [u_min, u_max]
     "--set mpc.u_max: u_initial (0.0) must lie in [u_min, u_max] = [-4.0, -1.0]"),
    ("paper2_lane_change_car.yaml", "mpc.w_ddelta=.inf",
     "--set mpc.w_ddelta: parameter 'w_ddelta' must be a finite number >= 0, got inf"),
    ("paper2_lane_change_car.yaml", "mpc.N=0", "--set mpc.N: parameter 'N' must be an integer in [1, 1000], got 0"),
    ("paper2_lane_change_car.yaml", "mpc.delta_initial=0.6",  # |delta_initial| above delta_max = 0.5
     "--set mpc.delta_initial: |delta_initial| (0.6) must be <= delta_max (0.5)"),
])
def test_set_values_outside_the_mpcs_ranges_are_refused(capsys, scenario, setting, message):
    err = problems_of(capsys, "check", "--static", str(SCENARIOS / scenario), "--set", setting)
    assert message in err, err


def test_every_bad_value_of_a_controller_is_listed_at_once(capsys):
    err = problems_of(capsys, "check", "--static", str(SCENARIOS / "paper2_lane_change_car.yaml"),
                      "--set", "mpc.N=0", "--set", "mpc.delta_max=.nan", "--set", "mpc.kf_r_Y=-1")
    assert "3 problems found" in err
    for key in ("N", "delta_max", "kf_r_Y"):
        assert f"--set mpc.{key}: " in err


def test_a_suite_matrix_value_outside_the_range_is_an_error_before_any_run(built_fmus, tmp_path, capsys):
    base_run(tmp_path, built_fmus["VehicleLongitudinal"], stop=1.0)
    suite = suite_file(tmp_path, """\
        gain: {parameter: ctrl.kp, values: [0.8, .nan, -.inf]}
        """, """\
        - {name: bounded, expr: "max(abs(ctrl.u)) <= 3.0"}
        """)
    for command in ("check", "validate"):
        args = [command, str(suite)] + (["--out", str(tmp_path / "v"), "--workers", "0"] if command == "validate"
                                         else [])
        err = problems_of(capsys, *args)
        assert "2 problems found" in err, err
        assert "set: ctrl.kp: parameter 'kp' must be a finite number >= 0, got nan" in err
        assert "set: ctrl.kp: parameter 'kp' must be a finite number >= 0, got -inf" in err


def test_export_ssp_refuses_a_bad_controller_parameter(tmp_path, capsys):
    err = problems_of(capsys, "export-ssp", str(DEMO), str(tmp_path / "x.ssp"), "--set", "ctrl.ki=.nan")
    assert "--set ctrl.ki: parameter 'ki' must be a finite number >= 0, got nan" in err
    assert not (tmp_path / "x.ssp").exists()


def test_a_set_value_of_a_source_signal_is_blamed_on_set_not_on_the_run_files_line(capsys):
    """Issue 25 item 25: a --set NaN was reported at the run file's line of the signal."""
    err = problems_of(capsys, "check", "--static", str(DEMO), "--set", "road.v_ref=.nan")
    assert "--set road.v_ref: signal 'v_ref': a constant must be a finite number, got nan" in err
    assert "demo_pi_speed.yaml:" not in err
