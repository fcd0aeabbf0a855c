"""The registered lateral controller: configuration, per-set defaults, signals, reset, errors."""

from __future__ import annotations

import math

import pytest

import controllers
from controllers.base import Controller, ParameterError
from controllers.lateral.mpc import PAPER_WEIGHTS, SET_DEFAULTS, LateralMPC, LateralMPCConfig

INPUTS = {"y": 0.0, "ydot": 0.0, "psi": 0.0, "psidot": 0.0, "X": 0.0, "Y": 0.0, "vx": 10.0, "delta": 0.0}


def test_registered_with_the_documented_defaults():
    assert "lateral_mpc" in controllers.names()
    mpc = controllers.create("lateral_mpc")
    assert isinstance(mpc, LateralMPC) and isinstance(mpc, Controller)
    c = mpc.config
    assert (c.sample_period, c.N, c.Nc, c.parameter_set, c.scenario) == (0.1, 20, 10, "passenger_car", "lane_change")
    assert (c.weights_preset, c.w_Y, c.w_psi, c.w_psidot, c.w_ddelta, c.w_delta) == ("paper", 2.0, 3.0, 0.0, 0.1, 0.0)
    assert (c.scheduling, c.vx_lin, c.estimator, c.disturbance_model) == ("scheduled", 1.0,
                                                                          "kalman", "steering_and_heading")
    assert (c.slack_weight, c.slack_weight_linear, c.alpha, c.eps_abs) == (100.0, 0.0, 1.0, 1e-5)
    r = c.resolved
    assert (r["delta_max"], r["delta_rate_max"], r["lane_width"]) == (0.5, 0.5, 4.0)
    assert (r["Cf"], r["Cr"], r["car_length"], r["car_width"], r["target_lane"]) == (19000.0, 33000.0, 5.0, 2.0, 1)


def test_small_car_defaults_and_overrides():
    c = controllers.create("lateral_mpc", {"parameter_set": "small_car"}).config
    r = c.resolved
    for name, value in SET_DEFAULTS["small_car"].items():
        assert r[name] == value
    assert (r["Cf"], r["Cr"], r["obstacle_length"], r["safe_zone_half_length"], r["safe_zone_half_width"]) == (47.0, 50.5, 0.55, 0.55, 1.0)
    c = controllers.create("lateral_mpc", {"parameter_set": "small_car", "Cf": 40.0, "lane_width": 1.2,
                                           "delta_max": 0.3}).config
    assert (c.vehicle.Cf, c.road.lane_width, c.resolved["delta_max"]) == (40.0, 1.2, 0.3)


def test_signals_and_one_step():
    mpc = controllers.create("lateral_mpc")
    assert [(s.name, s.unit) for s in mpc.inputs] == [
        ("y", "m"), ("ydot", "m/s"), ("psi", "rad"), ("psidot", "rad/s"), ("X", "m"), ("Y", "m"), ("vx", "m/s"),
        ("delta", "rad")]
    names = [s.name for s in mpc.outputs]
    assert names == ["delta_cmd", "ddelta", "y_ref", "psi_ref", "clearance", "clearance_min", "slack", "J",
                     "solve_time", "iterations", "status", "fallback", "d_delta", "d_psi", "vx_model",
                     "Cf_model", "Cr_model", "Cf_est", "Cr_est", "stiffness_trusted"]
    out = mpc.step(0.0, INPUTS)
    assert list(out) == names and all(isinstance(v, float) and math.isfinite(v) for v in out.values())
    assert out["status"] == 1.0 and out["fallback"] == 0.0 and out["vx_model"] == 10.0
    assert out["clearance"] == 1.0e6
    assert (out["Cf_model"], out["Cr_model"], out["stiffness_trusted"]) == (19000.0, 33000.0, 0.0)


def test_paper_preset_is_fixed_and_custom_weights_are_free():
    assert PAPER_WEIGHTS == {"w_Y": 2.0, "w_psi": 3.0, "w_psidot": 0.0, "w_ddelta": 0.1, "w_delta": 0.0}
    with pytest.raises(ParameterError, match="w_Y differ from the paper preset: set weights_preset: custom"):
        controllers.create("lateral_mpc", {"w_Y": 5.0})
    mpc = controllers.create("lateral_mpc", {"weights_preset": "custom", "w_Y": 5.0, "w_psidot": 0.5})
    assert mpc._qpdef.n_t == 3  # the yaw rate becomes a tracked output
    out = mpc.step(0.0, INPUTS)
    assert out["status"] == 1.0


def test_unknown_and_invalid_parameters_are_rejected():
    with pytest.raises(ParameterError, match="unknown parameter 'Nc_'.*did you mean 'Nc'"):
        controllers.create("lateral_mpc", {"Nc_": 5})
    with pytest.raises(ParameterError, match="must be one of"):
        controllers.create("lateral_mpc", {"scheduling": "adaptive"})
    with pytest.raises(ParameterError, match="must be one of"):
        controllers.create("lateral_mpc", {"parameter_set": "truck"})
    with pytest.raises(ParameterError, match="must be an integer"):
        controllers.create("lateral_mpc", {"N": 20.5})
    bad = [({"Nc": 30}, "Nc must be in"), ({"N": 0}, r"'N' must be an integer in \[1, 1000\], got 0"),
           ({"N": 100000}, r"'N' must be an integer in \[1, 1000\]"), ({"delta_max": -0.1}, "'delta_max' must be a finite number > 0, got -0.1"),
           ({"eps_abs": 0.0, "eps_rel": 0.0}, "cannot both be 0"),
           ({"delta_rate_max": 0.0}, "'delta_rate_max' must be a finite number > 0"), ({"target_lane": 0}, "target_lane != start_lane"),
           ({"target_lane": 2}, "lane 2 does not exist"), ({"delta_initial": 0.6}, "delta_initial"),
           ({"weights_preset": "custom", "w_psi": -1.0}, "'w_psi' must be a finite number >= 0"), ({"slack_weight": 0.0}, "slack_weight"),
           ({"vx_lin": 0.0}, "'vx_lin' must be a finite number > 0"), ({"kf_r_Y": 0.0}, "'kf_r_Y' must be a finite number > 0"), ({"alpha": 2.0}, "alpha"),
           ({"m": -1.0}, "'m' must be a finite number > 0"),
           ({"scenario": "obstacle", "obstacle_lane": 5}, "lane 5 does not exist"),
           ({"scenario": "lane_change", "lane_change_length": 0.0}, "'lane_change_length' must be a finite number > 0")]
    for values, message in bad:
        with pytest.raises(ParameterError, match=message):
            controllers.create("lateral_mpc", values)
    with pytest.raises(ParameterError, match="; "):  # several problems are reported together
        controllers.create("lateral_mpc", {"delta_max": -1.0, "delta_rate_max": -1.0})


def test_road_narrower_than_the_car_is_rejected():
    with pytest.raises(ParameterError, match="wider than the road"):
        controllers.create("lateral_mpc", {"lanes": 1, "lane_width": 1.5, "scenario": "lane_keep"})
    with pytest.raises(ParameterError, match="one-lane road"):
        controllers.create("lateral_mpc", {"lanes": 1, "scenario": "obstacle"})
    controllers.create("lateral_mpc", {"lanes": 1, "scenario": "lane_keep"})  # no target lane needed


def test_bad_inputs_raise():
    mpc = controllers.create("lateral_mpc")
    with pytest.raises(ValueError, match="vx must be > 0"):
        mpc.step(0.0, dict(INPUTS, vx=0.0))
    with pytest.raises(ValueError, match="inputs must be finite"):
        mpc.step(0.0, dict(INPUTS, Y=math.nan))
    measured = controllers.create("lateral_mpc", {"delta_source": "measured"})
    measured.step(0.0, INPUTS)
    with pytest.raises(ValueError, match="measured delta must be finite"):
        measured.step(0.1, dict(INPUTS, delta=math.inf))


def test_reset_restarts_the_controller():
    mpc = controllers.create("lateral_mpc", {"scenario": "obstacle"})
    first = [mpc.step(0.1 * k, dict(INPUTS, X=25.0 + k)) for k in range(5)]
    mpc.reset()
    again = [mpc.step(0.1 * k, dict(INPUTS, X=25.0 + k)) for k in range(5)]
    for a, b in zip(first, again):
        for key in ("delta_cmd", "y_ref", "clearance_min", "d_delta"):
            assert a[key] == pytest.approx(b[key], abs=1e-4)  # OSQP's tolerance: its rho is adapted


def test_config_is_frozen_and_built_by_make_config():
    c = controllers.make_config(LateralMPCConfig, {"N": 10, "Nc": 5, "lane_width": 3})
    assert (c.N, c.Nc, c.lane_width) == (10, 5, 3.0)
    with pytest.raises(AttributeError):
        c.N = 5


def test_safe_zone_is_given_in_half_sizes_and_the_old_names_say_so():
    import pytest

    from controllers.base import ParameterError, make_config
    from controllers.lateral.mpc import LateralMPCConfig

    config = make_config(LateralMPCConfig, {"scenario": "obstacle", "safe_zone_half_length": 5.0,
                                            "safe_zone_half_width": 4.0})
    obstacle = config.obstacle
    assert (obstacle.safe_half_length, obstacle.safe_half_width) == (5.0, 4.0)
    for old, new in (("safe_zone_x", "safe_zone_half_length"), ("safe_zone_y", "safe_zone_half_width")):
        with pytest.raises(ParameterError, match=f"parameter '{old}' is now '{new}' \\(a half size"):
            make_config(LateralMPCConfig, {old: 5.0})
