"""Controller parameters outside their ranges on the export routes (issue 25 items 1 and 17).

``cosim export-controller`` (native C and ``--python``) checks its ``--set`` values with the
controller's own ranges before anything is built, and the ``--python`` FMU checks the values an
importer sets with the same ranges when its initialisation ends (its slave calls make_config).
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from fmu_driver import Plant

from cosim.cli import main
from cosim.export.controller_fmu import build_controller_fmu

HUGE = "1" + "0" * 400


@pytest.mark.parametrize("controller, setting, message", [
    ("pi_speed", "kp=.nan", "parameter 'kp' must be a finite number >= 0, got nan"),
    ("pi_speed", "u_max=.nan", "parameter 'u_max' must be a number in (-inf, inf], got nan"),
    ("pi_speed", "ki=-.inf", "parameter 'ki' must be a finite number >= 0, got -inf"),
    ("pi_speed", "u_min=.inf", "parameter 'u_min' must be a number in [-inf, inf), got inf"),
    ("longitudinal_mpc", "W=[.nan, 0.25, 0.25, 0.25]", "parameter 'W[0]' must be a number in [0, 1], got nan"),
    ("lateral_mpc", "slack_weight=.inf", "parameter 'slack_weight' must be a finite number > 0, got inf"),
])
@pytest.mark.parametrize("form", ["--python", "native"])
def test_export_controller_refuses_a_value_outside_the_range_before_building(tmp_path, capsys, controller,
                                                                             setting, message, form):
    out = tmp_path / "x.fmu"
    extra = ["--python"] if form == "--python" else []
    assert main(["export-controller", controller, str(out), *extra, "--set", setting]) == 1
    err = capsys.readouterr().err
    assert err.startswith(f"cosim export-controller: error: controller '{controller}': ") and message in err, err
    assert "Traceback" not in err and not out.exists()


@pytest.mark.parametrize("controller, setting", [("longitudinal_mpc", "u_min=-.inf"),
                                                 ("longitudinal_mpc", "du_max=.inf")])
def test_a_bound_the_python_controller_takes_as_infinite_has_no_native_form(tmp_path, capsys, controller, setting):
    """u_min = -inf (no lower bound) is a valid Python parameter; the native FMU's parameters are
    finite numbers: refused before the build, naming it (not the generated model.yaml)."""
    out = tmp_path / "x.fmu"
    assert main(["export-controller", controller, str(out), "--set", setting]) == 1
    err = capsys.readouterr().err
    name = setting.split("=")[0]
    assert f"controller '{controller}': {name} = " in err and "cannot be a parameter of the native FMU" in err
    assert "--python" in err and "model.yaml" not in err and not out.exists()


def test_native_export_names_a_huge_integer_parameter(tmp_path, capsys):
    out = tmp_path / "x.fmu"
    assert main(["export-controller", "longitudinal_mpc", str(out), "--set", f"max_iter=1{'0' * 30}"]) == 1
    err = capsys.readouterr().err
    assert "parameter 'max_iter' must be an integer in [1, 2147483647], got 100000... (31 digits)" in err
    assert not out.exists()


@pytest.fixture(scope="module")
def pi_fmu(tmp_path_factory) -> Path:
    return build_controller_fmu("pi_speed", tmp_path_factory.mktemp("pi") / "pi_speed.fmu")


@pytest.mark.parametrize("values, message", [
    ({"u_max": math.nan}, "parameter 'u_max' must be a number in (-inf, inf], got nan"),
    ({"kp": math.inf}, "parameter 'kp' must be a finite number >= 0, got inf"),
    ({"g": -1.0}, "parameter 'g' must be a finite number > 0, got -1.0"),
])
def test_the_python_fmu_checks_what_an_importer_sets_when_initialisation_ends(pi_fmu, values, message):
    from fmpy.fmi1 import FMICallException

    with Plant(pi_fmu) as ctrl:
        ctrl.initialize(**values)  # the slave logs the reason (it must not raise here, see controller_slave)
        with pytest.raises(FMICallException):
            ctrl.do_step(0.0, 0.1)
        assert message in ctrl.text(), ctrl.text()


@pytest.mark.parametrize("form", [["--python"], []])
def test_a_401_digit_set_value_is_refused_as_it_is_read_in_one_short_line(tmp_path, capsys, form):
    out = tmp_path / "x.fmu"
    assert main(["export-controller", "longitudinal_mpc", str(out), *form, "--set", f"m={HUGE}"]) == 1
    err = capsys.readouterr().err
    assert ("--set: m: cannot read the value '10000000000000000000... (401 characters)': the integer 100000... "
            "(401 digits) is too large for a number") in err
    assert len(err) < 400 and "Traceback" not in err and not out.exists()
