"""CARIMA prediction matrices against a direct recursion of the difference equation (eq 5)."""

from __future__ import annotations

import numpy as np
import pytest

from controllers.errors import ShapeError
from controllers.longitudinal.carima import (
    CarimaModel,
    PredictionBuilder,
    free_response,
    integrate,
    prediction_matrices,
    stacked_matrices,
)

# (n, m, ny, nu) drawn once with a fixed seed, plus the edge cases n = 0, nu = ny, nu = 1, m > ny.
_RNG = np.random.default_rng(20260613)
CASES = [tuple(int(v) for v in (_RNG.integers(0, 5), _RNG.integers(1, 5), ny, _RNG.integers(1, ny + 1)))
         for ny in _RNG.integers(1, 25, size=16)]
CASES += [(0, 1, 5, 5), (2, 1, 20, 5), (3, 4, 6, 1), (2, 7, 4, 2), (5, 1, 3, 3)]


def recursion(A, b, y_past, du_past, du_future, ny):
    """y_{k+1..k+ny} by stepping eq 5 forward, du = 0 after the input horizon."""
    n, m = len(A) - 1, len(b)
    y = {-i: y_past[i] for i in range(n)}            # y[0] = y_k, y[-1] = y_{k-1}, ...
    du = {-(i + 1): du_past[i] for i in range(m - 1)}  # du[-1] = du_{k-1}, ...
    du.update({j: du_future[j] for j in range(len(du_future))})
    for j in range(1, ny + 1):  # y_{k+j}
        acc = sum(b[i - 1] * du.get(j - i, 0.0) for i in range(1, m + 1))
        acc -= sum(A[i] * y.get(j - i, 0.0) for i in range(1, n + 1))
        y[j] = acc
    return np.array([y[j] for j in range(1, ny + 1)])


def random_model(rng, n, m):
    a = np.concatenate([[1.0], rng.normal(scale=0.4, size=max(n - 1, 0))])
    A = integrate(a) if n >= 1 else np.array([1.0])
    return CarimaModel(A=A[: n + 1], b=rng.normal(size=m))


@pytest.mark.parametrize("n, m, ny, nu", CASES)
def test_prediction_reproduces_the_recursion(n, m, ny, nu):
    rng = np.random.default_rng(n * 1000 + m * 100 + ny * 10 + nu)
    model = random_model(rng, n, m)
    pm = prediction_matrices(model, ny, nu)
    assert pm.H.shape == (ny, nu) and pm.P.shape == (ny, m - 1) and pm.Q.shape == (ny, n)
    for _ in range(3):
        y_past, du_past, x = rng.normal(size=n), rng.normal(size=m - 1), rng.normal(size=nu)
        expected = recursion(model.A, model.b, y_past, du_past, x, ny)
        predicted = pm.H @ x + free_response(pm, du_past, y_past)
        np.testing.assert_allclose(predicted, expected, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("n, m, ny, nu", CASES[:8])
def test_stacked_matrices_are_the_stacked_recursion(n, m, ny, nu):
    rng = np.random.default_rng(7 + ny)
    model = random_model(rng, n, m)
    C_A, C_b, H_A, H_b = stacked_matrices(model, ny, nu)
    y_past, du_past, x = rng.normal(size=n), rng.normal(size=m - 1), rng.normal(size=nu)
    y_fut = recursion(model.A, model.b, y_past, du_past, x, ny)
    # C_A y_fut + H_A y_past = C_b du_fut + H_b du_past
    np.testing.assert_allclose(C_A @ y_fut + H_A @ y_past, C_b @ x + H_b @ du_past, atol=1e-9)
    assert np.allclose(np.triu(C_A, 1), 0) and np.allclose(np.diag(C_A), 1)


def test_free_response_sign_is_minus_q():
    # A pure integrator of the increments, y_{k+1} = y_k + b du_k (n = 1): the free response is y_k,
    # so Q must be -1 per row and phi = -Q y_past = +y_k. The paper's "+ Q" would give -y_k.
    model = CarimaModel(A=[1.0, -1.0], b=[0.5])
    pm = prediction_matrices(model, ny=4, nu=2)
    np.testing.assert_allclose(pm.Q, -np.ones((4, 1)))
    np.testing.assert_allclose(free_response(pm, [], [3.0]), 3.0 * np.ones(4))


def test_builder_is_reusable_and_checks_orders():
    builder = PredictionBuilder(2, 1, 10, 3)
    rng = np.random.default_rng(1)
    m1, m2 = random_model(rng, 2, 1), random_model(rng, 2, 1)
    first = builder.build(m1).H.copy()
    builder.build(m2)
    np.testing.assert_array_equal(builder.build(m1).H, first)
    with pytest.raises(ShapeError, match="orders"):
        builder.build(random_model(rng, 3, 1))


def test_invalid_models_and_horizons_are_rejected():
    with pytest.raises(ValueError, match="monic"):
        CarimaModel(A=[2.0, 1.0], b=[1.0])
    with pytest.raises(ShapeError, match="b must be a 1-D array"):
        CarimaModel(A=[1.0], b=[])
    with pytest.raises(ValueError, match="finite"):
        CarimaModel(A=[1.0, np.nan], b=[1.0])
    model = CarimaModel(A=[1.0, -1.0], b=[1.0])
    with pytest.raises(ValueError, match="nu"):
        prediction_matrices(model, ny=3, nu=4)
    with pytest.raises(ValueError, match="ny"):
        prediction_matrices(model, ny=0, nu=1)
    pm = prediction_matrices(model, 3, 1)
    with pytest.raises(ShapeError, match="y_past"):
        free_response(pm, [], [1.0, 2.0])
