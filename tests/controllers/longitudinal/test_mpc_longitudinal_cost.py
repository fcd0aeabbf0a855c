"""Cost (8) as x^T S x + x^T f + c: corrected form against direct evaluation, paper form against eq 9."""

from __future__ import annotations

import numpy as np
import pytest

from controllers.errors import ShapeError
from controllers.longitudinal.constraints import InputBounds, InputConstraints
from controllers.longitudinal.cost import CostBuilder

CASES = [(20, 5), (10, 10), (7, 1), (50, 8)]


def random_data(rng, ny, nu):
    return {"H": np.tril(rng.normal(size=(ny, nu))), "phi": rng.normal(10.0, 1.0, ny), "r": rng.normal(11.0, 1.0, ny),
                "v_k": float(rng.normal(10.0)), "u_prev": float(rng.normal()), "W": tuple(rng.dirichlet(np.ones(4)))}


def cost_8(x, H, phi, r, v_k, u_prev, W):
    """Cost (8) from its definition: speed error, speed increment, input level, input increment."""
    y = H @ x + phi
    dv = np.diff(np.concatenate([[v_k], y]))      # v_{k+1} - v_k, v_{k+2} - v_{k+1}, ...
    u = u_prev + np.cumsum(x)                     # u_k .. u_{k+nu-1}
    return W[0] * np.sum((r - y) ** 2) + W[1] * np.sum(dv**2) + W[2] * np.sum(u**2) + W[3] * np.sum(x**2)


@pytest.mark.parametrize("ny, nu", CASES)
def test_corrected_form_equals_direct_evaluation(ny, nu):
    rng = np.random.default_rng(ny * nu)
    data = random_data(rng, ny, nu)
    cost = CostBuilder(ny, nu).corrected(**data)
    for x in rng.normal(size=(5, nu)):
        assert cost.value(x) == pytest.approx(cost_8(x, **data), rel=1e-11)
    np.testing.assert_allclose(cost.S, cost.S.T, atol=1e-12)


@pytest.mark.parametrize("ny, nu", CASES)
def test_corrected_form_matches_the_notes_formulas(ny, nu):
    rng = np.random.default_rng(ny + nu)
    d = random_data(rng, ny, nu)
    H, phi, r, v, u, (w1, w2, w3, w4) = d["H"], d["phi"], d["r"], d["v_k"], d["u_prev"], d["W"]
    E, L = np.tril(np.ones((nu, nu))), np.ones(nu)
    D = np.eye(ny) - np.eye(ny, k=-1)
    e1 = np.eye(ny)[0]
    S = w1 * H.T @ H + w2 * H.T @ D.T @ D @ H + w3 * E.T @ E + w4 * np.eye(nu)
    f = 2 * (w1 * H.T @ (phi - r) + w2 * H.T @ D.T @ (D @ phi - e1 * v) + w3 * E.T @ L * u)
    c = w1 * np.sum((r - phi) ** 2) + w2 * np.sum((D @ phi - e1 * v) ** 2) + w3 * nu * u**2
    cost = CostBuilder(ny, nu).corrected(**d)
    np.testing.assert_allclose(cost.S, S, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(cost.f, f, rtol=1e-10, atol=1e-9)
    assert cost.c == pytest.approx(c, rel=1e-10)


@pytest.mark.parametrize("ny, nu", CASES)
def test_paper_form_is_the_literal_eq_9_with_the_q_sign_fixed(ny, nu):
    rng = np.random.default_rng(3 * ny + nu)
    d = random_data(rng, ny, nu)
    H, phi, r, (w1, w2, w3, w4) = d["H"], d["phi"], d["r"], d["W"]
    du_hist = rng.normal(size=nu)
    cost = CostBuilder(ny, nu).paper(H, phi, r, du_hist, d["W"])
    # eq 9 as printed, with P du_past + Q y_past replaced by phi = P du_past - Q y_past
    S = (w1 + w2) * H.T @ H + (w3 + w4) * np.eye(nu)
    f = 2 * ((w1 + w2) * H.T @ phi - w1 * H.T @ r + w3 * du_hist)
    np.testing.assert_allclose(cost.S, S, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(cost.f, f, rtol=1e-10, atol=1e-9)
    # ... and with its constant it is W1|r - y|^2 + W2|y|^2 + W3|x + du_hist|^2 + W4|x|^2
    for x in rng.normal(size=(3, nu)):
        y = H @ x + phi
        direct = w1 * np.sum((r - y) ** 2) + w2 * np.sum(y**2) + w3 * np.sum((x + du_hist) ** 2) + w4 * np.sum(x**2)
        assert cost.value(x) == pytest.approx(direct, rel=1e-11)


def test_weight_changes_are_picked_up():
    rng = np.random.default_rng(5)
    d = random_data(rng, 12, 4)
    builder = CostBuilder(12, 4)
    first = builder.corrected(**d)
    d2 = dict(d, W=(0.1, 0.2, 0.3, 0.4))
    second = builder.corrected(**d2)
    x = rng.normal(size=4)
    assert second.value(x) == pytest.approx(cost_8(x, **d2), rel=1e-11)
    assert first.value(x) == pytest.approx(cost_8(x, **d), rel=1e-11)  # results do not alias the buffer


def test_shape_and_weight_errors_name_the_argument():
    builder = CostBuilder(6, 2)
    good = {"H": np.zeros((6, 2)), "phi": np.zeros(6), "r": np.zeros(6), "v_k": 0.0, "u_prev": 0.0, "W": (0.25,) * 4}
    with pytest.raises(ShapeError, match="H must have shape"):
        builder.corrected(**dict(good, H=np.zeros((2, 6))))
    with pytest.raises(ShapeError, match="phi"):
        builder.corrected(**dict(good, phi=np.zeros(5)))
    with pytest.raises(ShapeError, match="4 weights"):
        builder.corrected(**dict(good, W=(1.0, 0.0)))
    with pytest.raises(ValueError, match=">= 0"):
        builder.corrected(**dict(good, W=(1.0, -0.5, 0.25, 0.25)))
    with pytest.raises(ShapeError, match="du_hist"):
        builder.paper(good["H"], good["phi"], good["r"], np.zeros(3), good["W"])


@pytest.mark.parametrize("u_prev", [-4.0, -1.3, 0.0, 2.9])
def test_two_sided_bounds_equal_the_paper_eq_11(u_prev):
    bounds = InputBounds()
    con = InputConstraints(bounds, 5)
    l, u = con.bounds(u_prev)
    M, d = con.one_sided(u_prev)
    A = con.A.toarray()
    rng = np.random.default_rng(11)
    for x in rng.uniform(-0.6, 0.6, size=(400, 5)):
        two_sided = bool(np.all(l <= A @ x) and np.all(A @ x <= u))
        assert two_sided == bool(np.all(M @ x <= d))
        direct = bool(np.all((x >= -0.25) & (x <= 0.25)) and np.all((u_prev + np.cumsum(x) >= -4) & (u_prev + np.cumsum(x) <= 3)))
        assert two_sided == direct


def test_input_bounds_are_validated():
    with pytest.raises(ValueError, match="u_min"):
        InputBounds(u_min=3.0, u_max=3.0)
    with pytest.raises(ValueError, match="holding u must be feasible"):
        InputBounds(du_min=0.1, du_max=0.2)
