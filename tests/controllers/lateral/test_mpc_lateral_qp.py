"""The lateral MPC's QP: condensed prediction, cost, constraints, an independent cvxpy solve, bounds."""

from __future__ import annotations

import numpy as np
import pytest
from lateral_plant import closed_loop
from project import require_module

import controllers
from controllers.lateral.bicycle_model import PARAMETER_SETS, discretise, road_frame_matrices
from controllers.lateral.estimator import augment
from controllers.lateral.qp import CondensedPrediction, LateralQP

TIGHT = {"eps_abs": 1e-10, "eps_rel": 1e-10, "max_iter": 200000, "alpha": 1.6}


def augmented(name="passenger_car", vx=10.0):
    return augment(*discretise(*road_frame_matrices(PARAMETER_SETS[name], vx), 0.1), "steering_and_heading")


def simulate(aug, z0, delta, N):
    """States z_1..z_N for angles delta (Nc), the last held."""
    z, out = z0.copy(), []
    for i in range(N):
        z = aug.A @ z + aug.B[:, 0] * delta[min(i, len(delta) - 1)]
        out.append(z)
    return np.array(out)


@pytest.mark.parametrize("N, Nc", [(20, 10), (10, 10), (15, 1), (50, 7)])
def test_condensed_prediction_equals_a_direct_simulation(N, Nc):
    aug = augmented()
    rows = np.array([np.eye(6)[0], np.eye(6)[2], np.eye(6)[3]])
    pred = CondensedPrediction.build(aug.A, aug.B, rows, N, Nc)
    rng = np.random.default_rng(N + Nc)
    for _ in range(3):
        z0, delta = rng.normal(size=6), 0.1 * rng.normal(size=Nc)
        states = simulate(aug, z0, delta, N)
        np.testing.assert_allclose(pred.Psi @ z0 + pred.G @ delta, (states @ rows.T).ravel(), rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(pred.Psi_Y @ z0 + pred.G_Y @ delta, states[:, 0], rtol=1e-10, atol=1e-12)


def test_cost_and_constraints_equal_their_definitions():
    aug, N, Nc = augmented(), 20, 8
    rows = np.array([np.eye(6)[0], np.eye(6)[2]])
    pred = CondensedPrediction.build(aug.A, aug.B, rows, N, Nc)
    w_Y, w_psi, w_dd, w_d, rho, rho_lin = 2.0, 3.0, 0.1, 0.7, 100.0, 5.0
    qp = LateralQP(N, Nc, [w_Y, w_psi], w_dd, w_d, rho, rho_lin)
    rng = np.random.default_rng(1)
    z = rng.normal(size=6)
    delta_prev, d_delta = 0.05, float(z[4])
    r = rng.normal(size=2 * N)
    lo, hi = rng.normal(size=N) - 3, rng.normal(size=N) + 3
    vec = qp.vectors(pred, qp.GtW(pred), z, delta_prev, r, lo, hi, 0.05, 0.5, d_delta)
    P, A = qp.P(pred), qp.A(pred)
    for _ in range(5):
        x = rng.normal(size=Nc + 1)
        delta, s = x[:Nc], x[Nc]
        states = simulate(aug, z, delta, N)
        Y, psi = states[:, 0], states[:, 2]
        applied = np.array([delta[min(i, Nc - 1)] for i in range(N)])
        J = (w_Y * np.sum((Y - r[0::2]) ** 2) + w_psi * np.sum((psi - r[1::2]) ** 2)
             + w_dd * np.sum(np.diff(np.r_[delta_prev, delta]) ** 2) + w_d * np.sum((applied + d_delta) ** 2)
             + rho * s**2 + rho_lin * s)
        assert 0.5 * x @ P @ x + vec.q @ x + vec.c == pytest.approx(J, rel=1e-10)
        Ax = A @ x
        np.testing.assert_allclose(Ax[:Nc], delta)
        np.testing.assert_allclose(Ax[Nc:2 * Nc], np.diff(np.r_[0.0, delta]))
        np.testing.assert_allclose(Ax[2 * Nc:2 * Nc + N] - vec.l[2 * Nc:2 * Nc + N], Y + s - lo)
        np.testing.assert_allclose(vec.u[2 * Nc + N:2 * Nc + 2 * N] - Ax[2 * Nc + N:2 * Nc + 2 * N], hi - (Y - s))
    assert (vec.l[Nc], vec.u[Nc]) == (pytest.approx(0.0), pytest.approx(0.1))  # delta_prev -+ rate Ts
    assert vec.l[-1] == 0.0 and vec.u[-1] == np.inf
    # the fixed sparsity patterns hold every value the dense matrices can take
    assert np.count_nonzero(qp.A_sparse(pred).toarray() != A) == 0
    assert np.count_nonzero(qp.P_sparse(pred).toarray() != np.triu(P)) == 0


def _step_data(parameters, inputs_sequence):
    """Step a fresh controller through inputs; return it and the data of its last QP."""
    mpc = controllers.create("lateral_mpc", parameters)
    for t, inputs in enumerate(inputs_sequence):
        delta_prev = mpc._delta_prev
        out = mpc.step(0.1 * t, inputs)
    c = mpc.config
    preview = mpc._reference.preview(inputs["X"], inputs["vx"], c.sample_period, c.N)
    return mpc, out, delta_prev, mpc._z, preview


def _independent_solve(cp, mpc, delta_prev, z, preview):
    c = mpc.config
    r = c.resolved
    aug = mpc._op_in_qp.aug
    N, Nc = c.N, c.Nc
    delta, s = cp.Variable(Nc), cp.Variable()
    zk, cost, cons = z, 0, [s >= 0, cp.abs(delta) <= r["delta_max"],
                            cp.abs(delta[0] - delta_prev) <= r["delta_rate_max"] * c.sample_period,
                            cp.abs(cp.diff(delta)) <= r["delta_rate_max"] * c.sample_period]
    for i in range(N):
        zk = aug.A @ zk + aug.B[:, 0] * delta[min(i, Nc - 1)]
        cost += c.w_Y * cp.square(zk[0] - preview.Y_ref[i]) + c.w_psi * cp.square(zk[2] - preview.psi_ref[i])
        cons += [zk[0] + s >= preview.Y_lo[i], zk[0] - s <= preview.Y_hi[i]]
    cost += c.w_ddelta * cp.sum_squares(cp.diff(cp.hstack([delta_prev, delta]))) + c.slack_weight * cp.square(s)
    problem = cp.Problem(cp.Minimize(cost), cons)
    problem.solve(solver=cp.CLARABEL, tol_gap_abs=1e-12, tol_gap_rel=1e-12, tol_feas=1e-12)
    return np.r_[delta.value, s.value], problem


def test_one_step_with_active_constraints_equals_an_independent_cvxpy_solve():
    cp = require_module("cvxpy", "independent QP solve")
    # a late obstacle (detected 15 m ahead at 10 m/s): the rate limit and the soft bound bind
    params = dict(TIGHT, parameter_set="passenger_car", scenario="obstacle", lanes=3, start_lane=1,
                  detection_distance=15.0)
    steps = [{"y": 0.0, "ydot": 0.0, "psi": 0.0, "psidot": 0.0, "X": X, "Y": 0.0, "vx": 10.0, "delta": 0.0}
             for X in (30.0, 36.0, 37.0)]
    mpc, out, delta_prev, z, preview = _step_data(params, steps)
    x = mpc.last_result.x
    expected, problem = _independent_solve(cp, mpc, delta_prev, z, preview)
    np.testing.assert_allclose(x, expected, atol=2e-6)
    rate = mpc.config.resolved["delta_rate_max"] * 0.1
    assert np.sum(np.isclose(np.abs(np.diff(np.r_[delta_prev, expected[:-1]])), rate, atol=1e-7)) >= 3
    assert expected[-1] > 1e-3  # the soft obstacle bound is violated in the plan: the slack is active
    assert out["J"] == pytest.approx(problem.value, rel=1e-6)
    assert out["slack"] == pytest.approx(expected[-1], abs=2e-6)


def test_one_step_with_inactive_constraints_equals_the_unconstrained_minimiser():
    params = dict(TIGHT, parameter_set="small_car")
    mpc, _, delta_prev, z, preview = _step_data(
        params, [{"y": 0.0, "ydot": 0.0, "psi": 0.0, "psidot": 0.0, "X": X, "Y": 0.0, "vx": 1.0, "delta": 0.0}
                 for X in (0.0, 0.5)])
    op, qp = mpc._op_in_qp, mpc._qpdef
    c = mpc.config
    r = np.column_stack([preview.Y_ref, preview.psi_ref]).ravel()
    vec = qp.vectors(op.pred, op.GtW, z, delta_prev, r, preview.Y_lo, preview.Y_hi,
                     c.resolved["delta_rate_max"] * 0.1, c.resolved["delta_max"])
    x = -np.linalg.solve(op.P, vec.q)
    assert x[-1] == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(mpc.last_result.x, x, atol=1e-8)


@pytest.mark.parametrize("case", ["small_obstacle_late", "car_lane_change_20"])
def test_steering_command_respects_angle_and_rate_bounds_in_every_step(case):
    if case == "small_obstacle_late":
        params = {"parameter_set": "small_car", "scenario": "obstacle", "lanes": 3, "start_lane": 1,
                  "detection_distance": 3.0}
        vx, duration = 3.0, 6.0
    else:
        params = {"parameter_set": "passenger_car", "lane_change_length": 25.0}
        vx, duration = 20.0, 6.0
    log, mpc = closed_loop(params, vx, duration)
    r = mpc.config.resolved
    delta = log["delta_cmd"]
    steps = np.diff(np.r_[0.0, delta])
    assert np.all(np.abs(delta) <= r["delta_max"])
    assert np.all(np.abs(steps) <= r["delta_rate_max"] * 0.1)
    # the bounds are reached (so the test exercises them), and the reported increment is exact
    assert np.abs(steps).max() == pytest.approx(r["delta_rate_max"] * 0.1, abs=1e-5)
    np.testing.assert_array_equal(log["ddelta"], steps)


def test_qp_matrices_are_sent_only_when_the_model_changes(monkeypatch):
    mpc = controllers.create("lateral_mpc", {"parameter_set": "small_car"})
    calls = []
    update = mpc._qp.update

    def spy(**kw):
        calls.append(sorted(k for k, v in kw.items() if v is not None))
        update(**kw)

    monkeypatch.setattr(mpc._qp, "update", spy)
    inputs = {"y": 0.0, "ydot": 0.0, "psi": 0.0, "psidot": 0.0, "X": 0.0, "Y": 0.0, "delta": 0.0}
    for k, vx in enumerate([1.0, 1.0, 1.0, 2.0, 2.0, 1.0]):
        mpc.step(0.1 * k, dict(inputs, X=0.1 * k, vx=vx))
    with_matrices = [i for i, keys in enumerate(calls) if "P" in keys]
    assert with_matrices == [3, 5]  # setup was at vx_lin = 1; then only the speed changes
    assert all(keys == ["l", "q", "u"] for i, keys in enumerate(calls) if i not in with_matrices)
