"""The registered controller: configuration, signals, reset and the fallback flag."""

from __future__ import annotations

import math

import numpy as np
import pytest

import controllers
from controllers.base import Controller, ParameterError
from controllers.longitudinal.cost import CostBuilder
from controllers.longitudinal.mpc import LongitudinalMPC, LongitudinalMPCConfig
from controllers.longitudinal.prediction_model import ModelStructure, VehiclePredictor
from controllers.longitudinal.vehicle_model import VehicleParameters

INPUT = {"v": 18.0, "v_ref": 20.0, "theta": 0.0, "s": 0.3}


def test_registered_with_the_documented_defaults():
    assert "longitudinal_mpc" in controllers.names()
    mpc = controllers.create("longitudinal_mpc")
    assert isinstance(mpc, LongitudinalMPC) and isinstance(mpc, Controller)
    c = mpc.config
    assert (c.sample_period, c.ny, c.nu) == (0.1, 20, 5)
    assert (c.u_min, c.u_max, c.du_min, c.du_max) == (-4.0, 3.0, -0.25, 0.25)
    assert (c.m, c.Cd, c.Af, c.rho, c.Cr, c.g, c.k_beta, c.v_eps) == (1500.0, 0.30, 2.2, 1.2, 0.015, 9.81, 2.0, 0.1)
    assert (c.weights, c.cost_form, c.linearisation, c.Ks) == ("adaptive", "corrected", "every_step", 0.5)
    assert (c.score_LS, c.score_IM, c.score_VR) == (1.0, 2.0, 3.0)


def test_signals():
    mpc = controllers.create("longitudinal_mpc")
    assert [(s.name, s.unit) for s in mpc.inputs] == [("v", "m/s"), ("v_ref", "m/s"), ("theta", "rad"), ("s", "1")]
    names = [s.name for s in mpc.outputs]
    assert names == ["u", "du", "v_ref", "theta", "s", "W1", "W2", "W3", "W4", "J", "solve_time", "iterations",
                     "status", "fallback"]
    out = mpc.step(0.0, INPUT)
    assert list(out) == names and all(isinstance(v, float) for v in out.values())
    assert (out["v_ref"], out["theta"], out["s"]) == (20.0, 0.0, 0.3)
    assert sum(out[f"W{i}"] for i in range(1, 5)) == pytest.approx(1.0)
    assert out["status"] == 1.0 and out["fallback"] == 0.0 and out["solve_time"] > 0


def test_unknown_parameters_are_rejected_with_a_suggestion():
    with pytest.raises(ParameterError, match="unknown parameter 'nyy'.*did you mean 'ny'"):
        controllers.create("longitudinal_mpc", {"nyy": 10})
    with pytest.raises(ParameterError, match="must be one of"):
        controllers.create("longitudinal_mpc", {"cost_form": "literal"})
    with pytest.raises(ParameterError, match="must be an integer"):
        controllers.create("longitudinal_mpc", {"ny": 2.5})


@pytest.mark.parametrize("parameters, message", [
    ({"ny": 4, "nu": 5}, "nu must be in"),
    ({"ny": -3}, r"'ny' must be an integer in \[1, 1000\], got -3"),
    ({"ny": 100000}, r"'ny' must be an integer in \[1, 1000\]"),  # a horizon whose dense matrices would not fit in memory
    ({"eps_abs": 0.0, "eps_rel": 0.0}, "cannot both be 0"),  # OSQP would refuse them with a traceback
    ({"nu": 0}, r"'nu' must be an integer in \[1, 1000\], got 0"),
    ({"u_min": 3.0}, "u_min"),
    ({"du_min": 0.3}, "du_min"),
    ({"sample_period": 0.0}, "sample_period"),
    ({"W": [0.5, 0.5, 0.5, 0.5]}, "sum to 1"),
    ({"W": [1.0, 0.0, 0.0]}, "4 weights"),
    ({"Ks": 1.5}, "Ks"),
    ({"m": -1.0}, "'m' must be a finite number > 0, got -1.0"),
    ({"score_LS": 5.0}, "LS <= IM <= VR"),
    ({"u_initial": 5.0}, "u_initial"),
    ({"input_delay_steps": -1}, "input_delay_steps"),
    ({"slip_rows": ["[-1, 0)", "[0.1, 0.5)", "[0.5, 0.8)", "[0.8, 1]", "[0, 0.1)"]}, None),  # valid, reordered
    ({"slip_rows": ["[-1, 0)", "[0.1, 0.2)", "[0.2, 0.5)", "[0.5, 0.8)", "[0.8, 1]"]}, "gap"),
    ({"grade_priorities": ["LS LS VR", "VR LS LS VR", "LS LS LS VR"]}, "4 priorities"),
    ({"max_iter": 0}, "max_iter"),
    ({"max_consecutive_fallbacks": -1}, "max_consecutive_fallbacks"),
])
def test_invalid_values_are_rejected(parameters, message):
    if message is None:
        controllers.create("longitudinal_mpc", parameters)
        return
    with pytest.raises(ParameterError, match=message):
        controllers.create("longitudinal_mpc", parameters)


def test_config_is_frozen():
    with pytest.raises(AttributeError):
        LongitudinalMPCConfig().ny = 3  # type: ignore[misc]


def test_non_finite_inputs_and_road_conditions_outside_the_tables_raise():
    mpc = controllers.create("longitudinal_mpc")
    with pytest.raises(ValueError, match="finite"):
        mpc.step(0.0, dict(INPUT, v=math.nan))
    with pytest.raises(ValueError, match="outside"):
        mpc.step(0.0, dict(INPUT, s=1.5))


def test_reset_restarts_from_the_same_state():
    mpc = controllers.create("longitudinal_mpc")
    first = [mpc.step(0.1 * k, dict(INPUT, v=18.0 + 0.01 * k)) for k in range(5)]
    mpc.reset()
    again = [mpc.step(0.1 * k, dict(INPUT, v=18.0 + 0.01 * k)) for k in range(5)]
    for a, b in zip(first, again):
        assert a["u"] == pytest.approx(b["u"], abs=1e-9) and a["J"] == pytest.approx(b["J"], rel=1e-7)


def test_reported_cost_equals_direct_evaluation_of_cost_8():
    mpc = controllers.create("longitudinal_mpc", {"weights": "fixed", "W": [0.4, 0.2, 0.1, 0.3]})
    out = mpc.step(0.0, INPUT)  # first step: y_past = [v, v], u_prev = 0
    c = mpc.config
    predictor = VehiclePredictor(VehicleParameters(), c.sample_period, ModelStructure(), c.ny, c.nu)
    H, phi = predictor.predict(18.0, 0.0, 0.0, 0.3, np.array([18.0, 18.0]), np.zeros(0))
    x = mpc.last_result.x
    y = H @ x + phi
    dv = np.diff(np.concatenate([[18.0], y]))
    u = np.cumsum(x)
    direct = 0.4 * np.sum((20.0 - y) ** 2) + 0.2 * np.sum(dv**2) + 0.1 * np.sum(u**2) + 0.3 * np.sum(x**2)
    assert out["J"] == pytest.approx(direct, rel=1e-6)
    assert CostBuilder(c.ny, c.nu).corrected(H, phi, np.full(c.ny, 20.0), 18.0, 0.0, c.W).value(x) == pytest.approx(direct)


def test_paper_form_reports_cost_8_too():
    mpc = controllers.create("longitudinal_mpc", {"cost_form": "paper"})
    out = mpc.step(0.0, INPUT)
    assert out["status"] == 1.0 and out["J"] > 0


def test_solver_failure_is_flagged_and_the_shifted_plan_applied():
    mpc = controllers.create("longitudinal_mpc", {"weights": "fixed", "W": [0.5, 0.2, 0.0, 0.3]})
    mpc.step(0.0, INPUT)
    plan = mpc.last_result.x.copy()
    mpc._qp.set_settings(mpc._qp.settings.__class__(max_iter=1))  # force "maximum iterations reached"
    out = mpc.step(0.1, dict(INPUT, v=18.05, v_ref=25.0))
    assert out["fallback"] == 1.0 and out["status"] == 7.0
    assert out["du"] == pytest.approx(min(max(plan[1], -0.25), 0.25), abs=1e-12)  # clipped to its bound
