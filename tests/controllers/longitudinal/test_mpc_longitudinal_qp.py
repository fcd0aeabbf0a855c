"""The OSQP wrapper: optimality, warm start, fixed sparsity, fallback and settings."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from project import require_module

from controllers.base import ParameterError
from controllers.errors import InfeasibleQPError, ShapeError
from controllers.longitudinal.constraints import InputBounds, InputConstraints
from controllers.longitudinal.cost import CostBuilder
from controllers.qp import QPSettings, QPSolver, ShiftPlan, upper_triangle_pattern

TIGHT = QPSettings(eps_abs=1e-10, eps_rel=1e-10, max_iter=100000, polish=False)
SOLVED = 1


def mpc_qp(seed, ny=20, nu=5, scale=1.0):
    """A cost (8) QP of the longitudinal MPC shape with random prediction data."""
    rng = np.random.default_rng(seed)
    h = 0.1 * np.cumsum(0.95 ** np.arange(ny))
    H = np.array([[h[j - c] if j >= c else 0.0 for c in range(nu)] for j in range(ny)])
    phi = 15.0 + 0.1 * rng.normal(size=ny)
    cost = CostBuilder(ny, nu).corrected(H, phi, np.full(ny, 15.0 + scale), 15.0, 0.2, (0.4, 0.1, 0.1, 0.4))
    return cost, InputConstraints(InputBounds(), nu)


@pytest.mark.parametrize("direct_binding", [True, False])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_inactive_constraints_give_the_unconstrained_minimiser(seed, direct_binding):
    cost, con = mpc_qp(seed, scale=0.01)  # a small speed error: no bound is active
    l, u = con.bounds(0.2)
    qp = QPSolver(2 * cost.S, cost.f, con.A, l, u, TIGHT, direct_binding=direct_binding)
    res = qp.solve()
    expected = -np.linalg.solve(cost.S, cost.f) / 2
    assert res.status_val == SOLVED and not res.fallback
    assert np.all(con.A @ expected > l + 1e-3) and np.all(con.A @ expected < u - 1e-3)  # truly inactive
    np.testing.assert_allclose(res.x, expected, atol=1e-8)
    assert res.obj_val + cost.c == pytest.approx(cost.value(res.x), rel=1e-8)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_active_constraints_match_an_independent_solver(seed):
    cp = require_module("cvxpy", "independent QP solve")
    cost, con = mpc_qp(seed, scale=5.0)  # 5 m/s error: du and u bounds bind
    l, u = con.bounds(2.5)
    res = QPSolver(2 * cost.S, cost.f, con.A, l, u, TIGHT).solve()
    x = cp.Variable(5)
    A = con.A.toarray()
    problem = cp.Problem(cp.Minimize(cp.quad_form(x, cp.psd_wrap(cost.S)) + cost.f @ x), [A @ x >= l, A @ x <= u])
    problem.solve(solver=cp.CLARABEL, tol_gap_abs=1e-12, tol_gap_rel=1e-12, tol_feas=1e-12)
    active = (np.abs(A @ x.value - l) < 1e-6) | (np.abs(A @ x.value - u) < 1e-6)
    assert active.any()
    np.testing.assert_allclose(res.x, x.value, atol=1e-6)


def test_warm_start_needs_fewer_iterations_than_a_cold_start():
    settings = QPSettings(eps_abs=1e-6, eps_rel=1e-6)
    cost, con = mpc_qp(4, scale=3.0)
    l, u = con.bounds(0.0)
    qp = QPSolver(2 * cost.S, cost.f, con.A, l, u, settings, warm_start_shift=False)
    cold = qp.solve(warm_start=False)
    warm = qp.solve(warm_start=True)  # same QP, started from its own solution
    assert cold.status_val == warm.status_val == SOLVED
    assert warm.iterations < cold.iterations
    assert warm.iterations <= 2
    # a slightly perturbed QP (the next MPC step) still converges faster from the previous plan
    qp.update(q=cost.f * 1.01)
    warm_next = qp.solve(warm_start=True)
    cold_next = qp.solve(warm_start=False)
    assert warm_next.iterations < cold_next.iterations
    np.testing.assert_allclose(warm_next.x, cold_next.x, atol=1e-4)


@pytest.mark.parametrize("shift", [True, False])
def test_warm_start_starts_from_the_shifted_plan(shift):
    cost, con = mpc_qp(4, scale=0.01)  # constraints inactive
    l, u = con.bounds(0.0)
    qp = QPSolver(2 * cost.S, cost.f, con.A, l, u, QPSettings(eps_abs=1e-7, eps_rel=1e-7), warm_start_shift=shift)
    first = qp.solve(warm_start=False).x
    # the next QP's minimiser is exactly the shifted plan: only the shifted warm start is already there
    qp.update(q=-2 * cost.S @ ShiftPlan()(first))
    res = qp.solve()
    cold = qp.solve(warm_start=False)
    np.testing.assert_allclose(res.x, ShiftPlan()(first), atol=1e-5)
    if shift:
        assert res.iterations <= 2 < cold.iterations
    else:
        assert res.iterations > 2


def infeasible_qp(**kwargs):
    # x0 in [0, 1] and x0 in [2, 3] at once: OSQP reports primal infeasibility
    A = sp.csc_matrix(np.array([[1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]))
    return QPSolver(np.eye(3), np.array([-1.0, -1.0, -1.0]), A, np.array([0.0, 0.0, -1, -1]),
                    np.array([1.0, 1.0, 1, 1]), QPSettings(), **kwargs)


def test_infeasible_step_holds_the_shifted_plan_and_flags_it():
    qp = infeasible_qp()
    good = qp.solve()
    assert not good.fallback and good.status_val == SOLVED
    np.testing.assert_allclose(good.x, [1.0, 1.0, 1.0], atol=1e-4)
    qp.update(l=np.array([0.0, 2.0, -1, -1]), u=np.array([1.0, 3.0, 1, 1]))
    bad = qp.solve()
    assert bad.fallback and bad.status == "primal infeasible" and bad.status_val == 3
    np.testing.assert_array_equal(bad.x, ShiftPlan()(good.x))
    assert bad.consecutive_failures == 1 and np.isnan(bad.obj_val)
    again = qp.solve()
    np.testing.assert_array_equal(again.x, ShiftPlan()(bad.x))
    assert again.consecutive_failures == 2
    # recovery: a feasible QP solves again and resets the count
    qp.update(l=np.array([0.0, 0.0, -1, -1]), u=np.array([1.0, 1.0, 1, 1]))
    back = qp.solve()
    assert not back.fallback and back.consecutive_failures == 0


def test_contradictory_bounds_fall_back_without_calling_osqp():
    qp = infeasible_qp()
    good = qp.solve()
    qp.update(l=np.array([0.0, 0.0, 2.0, -1]), u=np.array([1.0, 1.0, 1.0, 1]))  # l > u in row 2
    bad = qp.solve()
    assert bad.fallback and bad.status == "primal infeasible (l > u)" and bad.iterations == 0
    np.testing.assert_array_equal(bad.x, ShiftPlan()(good.x))


def test_never_feasible_raises():
    qp = infeasible_qp()
    qp.update(l=np.array([0.0, 2.0, -1, -1]), u=np.array([1.0, 3.0, 1, 1]))
    with pytest.raises(InfeasibleQPError, match="no feasible plan") as info:
        qp.solve()
    assert info.value.status_val == 3 and info.value.consecutive_failures == 1


def test_too_many_consecutive_failures_raise():
    qp = infeasible_qp(max_consecutive_failures=2)
    qp.solve()
    qp.update(l=np.array([0.0, 2.0, -1, -1]), u=np.array([1.0, 3.0, 1, 1]))
    qp.solve()
    qp.solve()
    with pytest.raises(InfeasibleQPError, match="3 times in a row"):
        qp.solve()


def test_default_failure_budget_is_one_horizon():
    assert infeasible_qp().max_consecutive_failures == 3
    assert infeasible_qp(shift=ShiftPlan(block=3)).max_consecutive_failures == 1


def test_max_iterations_is_a_failure():
    cost, con = mpc_qp(2, scale=4.0)
    l, u = con.bounds(0.0)
    qp = QPSolver(2 * cost.S, cost.f, con.A, l, u, QPSettings(max_iter=4000))
    first = qp.solve(warm_start=False)
    qp.set_settings(QPSettings(max_iter=1))
    # re-solving the unchanged QP: OSQP 1.1.3 alone would report a stale "solved" here
    res = qp.solve(warm_start=False)
    assert res.fallback and res.status_val == 7 and res.status == "maximum iterations reached"
    np.testing.assert_array_equal(res.x, ShiftPlan()(first.x))
    with pytest.raises(ValueError, match="cannot change after setup"):
        qp.set_settings(QPSettings(scaling=3))


def test_reset_forgets_the_plan():
    qp = infeasible_qp()
    qp.solve()
    qp.reset()
    assert qp.plan is None
    qp.update(l=np.array([0.0, 2.0, -1, -1]), u=np.array([1.0, 3.0, 1, 1]))
    with pytest.raises(InfeasibleQPError):
        qp.solve()


def test_hessian_pattern_is_fixed_so_zero_weights_keep_it():
    cost, con = mpc_qp(1)
    l, u = con.bounds(0.0)
    qp = QPSolver(2 * cost.S, cost.f, con.A, l, u, TIGHT)
    assert qp._P.csc.nnz == 15  # full upper triangle of 5 x 5
    S_diag = np.diag(np.arange(1.0, 6.0))  # off-diagonal values become exactly zero: pattern unchanged
    qp.update(P=2 * S_diag, q=np.zeros(5))
    np.testing.assert_allclose(qp.solve().x, 0.0, atol=1e-9)
    qp.update(q=-2 * np.arange(1.0, 6.0))  # minimiser of x'S x - 2 d'x  is  x = 1
    np.testing.assert_allclose(qp.solve().x, np.clip(np.ones(5), -0.25, 0.25), atol=1e-7)


def test_sparse_pattern_rejects_values_outside_it():
    A = sp.csc_matrix(np.eye(3))
    qp = QPSolver(sp.diags([1.0, 1.0, 1.0], format="csc"), np.zeros(3), A, -np.ones(3), np.ones(3))
    with pytest.raises(ValueError, match="outside its fixed sparsity pattern"):
        qp.update(P=np.ones((3, 3)))
    qp.update(P=np.diag([2.0, 2.0, 2.0]), q=np.array([-1.0, 0.0, 0.0]))
    np.testing.assert_allclose(qp.solve().x, [0.5, 0.0, 0.0], atol=1e-4)
    pattern = upper_triangle_pattern(4)
    assert pattern.nnz == 10 and np.allclose(pattern.toarray(), 0)


def test_shapes_and_values_are_checked():
    _cost, con = mpc_qp(0)
    l, u = con.bounds(0.0)
    with pytest.raises(ShapeError, match="A must have shape"):
        QPSolver(np.eye(5), np.zeros(5), np.ones((10, 4)), l, u)
    with pytest.raises(ShapeError, match="q must have shape"):
        QPSolver(np.eye(5), np.zeros(4), con.A, l, u)
    with pytest.raises(ValueError, match="l <= u"):
        QPSolver(np.eye(5), np.zeros(5), con.A, u, l)
    qp = QPSolver(np.eye(5), np.zeros(5), con.A, l, u)
    with pytest.raises(ShapeError, match="P must have shape"):
        qp.update(P=np.eye(4))
    with pytest.raises(ValueError, match="q must be finite"):
        qp.update(q=np.full(5, np.nan))
    with pytest.raises(ValueError, match="NaN"):
        qp.update(l=np.full(10, np.nan))
    qp.update(l=np.full(10, -np.inf), u=np.full(10, np.inf), q=np.ones(5))  # infinite bounds are fine
    np.testing.assert_allclose(qp.solve().x, -np.ones(5), atol=1e-4)


def test_settings_are_explicit_and_unknown_keys_rejected():
    kwargs = QPSettings().osqp_kwargs()
    assert kwargs["verbose"] is False and kwargs["polishing"] is False and "polish" not in kwargs
    assert QPSettings.from_mapping({"eps_abs": 1e-6, "max_iter": 50}).max_iter == 50
    with pytest.raises(ParameterError, match="unknown parameter 'eps_ab'.*did you mean 'eps_abs'"):
        QPSettings.from_mapping({"eps_ab": 1e-6})
    with pytest.raises(ValueError, match="max_iter"):
        QPSettings(max_iter=0)


def test_no_output_on_stdout(capfd):
    cost, con = mpc_qp(0)
    l, u = con.bounds(0.0)
    qp = QPSolver(2 * cost.S, cost.f, con.A, l, u)
    for _ in range(3):
        qp.solve()
    assert capfd.readouterr().out == ""
