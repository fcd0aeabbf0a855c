"""Closed loop of the longitudinal MPC against a pure-Python simulation of the nonlinear eq 2."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import controllers
from controllers.longitudinal.vehicle_model import VehicleParameters, acceleration

P = VehicleParameters()
BOUNDS = {"u_min": -4.0, "u_max": 3.0, "du_min": -0.25, "du_max": 0.25}
NO_INPUT_PENALTY = {"weights": "fixed", "W": [0.5, 0.2, 0.0, 0.3]}


def closed_loop(parameters, v0, v_ref, theta=0.0, s=0.3, duration=40.0, tau=0.0, delay=0):
    """Sample-and-hold loop: the controller every Ts, eq 2 integrated by solve_ivp in between.

    ``tau`` > 0 adds a first-order actuator lag and ``delay`` a pure delay of that many samples
    between the command and the acceleration acting on the car (the default plant has neither).
    """
    mpc = controllers.create("longitudinal_mpc", parameters)
    Ts = mpc.sample_period
    steps = round(duration / Ts)
    x, queue, log = [v0, 0.0], [0.0] * delay, []

    def rhs(_, state, u):
        v, a_act = state
        force = a_act if tau > 0 else u
        return [acceleration(v, force, theta, s, P), (u - a_act) / tau if tau > 0 else 0.0]

    for k in range(steps):
        t = k * Ts
        out = mpc.step(t, {"v": x[0], "v_ref": v_ref(t), "theta": theta, "s": s})
        queue.append(out["u"])
        u_now = queue.pop(0)
        sol = solve_ivp(rhs, (0.0, Ts), x, args=(u_now,), rtol=1e-9, atol=1e-9)
        log.append(dict(out, t=t, v=x[0]))
        x = [float(sol.y[0, -1]), float(sol.y[1, -1])]
    return log, mpc


def column(log, key):
    return np.array([row[key] for row in log])


def step_reference(t):
    return 15.0 if t < 2.0 else 20.0


@pytest.mark.parametrize("linearisation", ["every_step", "fixed"])
def test_speed_step_has_no_steady_state_offset_on_a_flat_dry_road(linearisation):
    log, _ = closed_loop(dict(NO_INPUT_PENALTY, linearisation=linearisation), 15.0, step_reference, s=0.3)
    v, t = column(log, "v"), column(log, "t")
    assert v[t > 30.0] == pytest.approx(20.0, abs=2e-3)
    assert np.all(column(log, "fallback") == 0)
    assert np.all(column(log, "status") == 1)
    # it really moved: the step is tracked, not started at the target
    assert v[t < 2.0].max() < 15.1 and v.max() > 19.9


@pytest.mark.parametrize("theta_deg", [5.0, -8.0])
def test_integral_action_removes_the_offset_on_a_grade(theta_deg):
    log, _ = closed_loop(NO_INPUT_PENALTY, 20.0, lambda t: 20.0, theta=math.radians(theta_deg), s=0.1)
    v, t, u = column(log, "v"), column(log, "t"), column(log, "u")
    assert v[t > 30.0] == pytest.approx(20.0, abs=2e-3)
    # the steady input balances the grade, drag and rolling resistance of eq 2
    assert u[-1] == pytest.approx(-acceleration(20.0, 0.0, math.radians(theta_deg), 0.1, P), abs=1e-3)


@pytest.mark.parametrize("parameters", [NO_INPUT_PENALTY, {}, {"cost_form": "paper"}])
def test_inputs_never_leave_their_bounds(parameters):
    ref = lambda t: 15.0 if t < 1.0 else (30.0 if t < 15.0 else 5.0)
    log, _ = closed_loop(parameters, 15.0, ref, duration=30.0)
    u, du = column(log, "u"), column(log, "du")
    assert u.min() >= BOUNDS["u_min"] and u.max() <= BOUNDS["u_max"]
    assert du.min() >= BOUNDS["du_min"] and du.max() <= BOUNDS["du_max"]
    assert np.allclose(np.diff(np.concatenate([[0.0], u])), du, atol=1e-12)  # u_k = u_{k-1} + du_k
    assert du.max() == pytest.approx(BOUNDS["du_max"], abs=1e-4)  # the rate bound is active
    assert np.all(column(log, "fallback") == 0)


def test_general_prediction_path_tracks_a_plant_with_actuator_lag_and_delay():
    # prediction model with n = 3, m = 4 (lag + 2-sample delay) against a plant that has both
    params = dict(NO_INPUT_PENALTY, actuator_time_constant=0.3, input_delay_steps=2)
    log, _ = closed_loop(params, 15.0, step_reference, tau=0.3, delay=2)
    v, t, du = column(log, "v"), column(log, "t"), column(log, "du")
    assert v[t > 30.0] == pytest.approx(20.0, abs=2e-3)
    assert np.all(np.abs(du) <= 0.25)
    assert np.all(column(log, "fallback") == 0)


def test_paper_form_settles_at_w1_over_w1_plus_w2_of_the_reference():
    # errata check: the literal eq 9 penalises the speed itself (W2 |y|^2), so with du = 0 at steady
    # state its gradient W1 H'(y - r) + W2 H'y vanishes at y = W1 / (W1 + W2) r
    W = [0.4, 0.2, 0.1, 0.3]
    log, _ = closed_loop({"weights": "fixed", "W": W, "cost_form": "paper"}, 15.0, lambda t: 15.0, duration=60.0)
    assert log[-1]["v"] == pytest.approx(W[0] / (W[0] + W[1]) * 15.0, abs=1e-3)


def test_input_penalty_leaves_an_offset_as_cost_8_implies():
    # with W3 > 0 the optimum trades speed error against input level: a (small) steady offset
    log, _ = closed_loop({"weights": "fixed", "W": [0.4, 0.1, 0.2, 0.3]}, 20.0, lambda t: 20.0, s=0.3)
    assert 0.01 < 20.0 - log[-1]["v"] < 1.0


def test_telemetry_is_the_solver_result():
    log, mpc = closed_loop({}, 15.0, step_reference, duration=3.0)
    res = mpc.last_result
    assert log[-1]["J"] > 0 and np.isfinite(column(log, "J")).all()
    assert res is not None and not res.fallback
    assert log[-1]["solve_time"] == res.solve_time and log[-1]["iterations"] == res.iterations
