"""Vehicle model (corrected eq 2), its linearisation, ZOH, and the CARIMA prediction model."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from controllers.base import ParameterError
from controllers.longitudinal.carima import PredictionBuilder
from controllers.longitudinal.prediction_model import (
    ModelStructure,
    VehiclePredictor,
    vehicle_carima,
)
from controllers.longitudinal.vehicle_model import (
    VehicleParameters,
    acceleration,
    beta,
    discretise_zoh,
    linearise,
    zoh_scalar,
)

P = VehicleParameters()


def test_car_at_rest_on_flat_road_stays_at_rest():
    # The literal eq 2 would give -Cr beta g < 0 here; the smooth sign makes it zero.
    assert acceleration(0.0, 0.0, 0.0, 0.3, P) == 0.0


def test_forces_have_the_physical_signs():
    theta = math.radians(5)
    # at rest on a slope only gravity acts
    assert acceleration(0.0, 0.0, theta, 0.0, P) == pytest.approx(-P.g * math.sin(theta))
    # drag and rolling resistance oppose the motion in both directions
    forward, backward = acceleration(20.0, 0.0, 0.0, 0.0, P), acceleration(-20.0, 0.0, 0.0, 0.0, P)
    assert forward < 0 < backward
    assert forward == pytest.approx(-backward)
    drag = 0.5 * P.Cd * P.rho * P.Af * 20.0**2 / P.m
    rolling = P.Cr * P.g * math.tanh(20.0 / P.v_eps)
    assert forward == pytest.approx(-drag - rolling)


def test_beta_rises_with_slip_and_saturates():
    assert beta(0.0, 2.0) == 1.0
    assert beta(-0.5, 2.0) == beta(0.5, 2.0) == 2.0
    assert beta(1.0, 2.0) == beta(7.0, 2.0) == 3.0


@pytest.mark.parametrize("v0", [-3.0, 0.0, 0.05, 1.0, 20.0, 35.0])
@pytest.mark.parametrize("theta", [-0.2, 0.0, 0.15])
def test_linearisation_matches_central_differences(v0, theta):
    s, u0 = 0.4, 0.7
    lin = linearise(v0, u0, theta, s, P)
    h = 1e-6
    dfdv = (acceleration(v0 + h, u0, theta, s, P) - acceleration(v0 - h, u0, theta, s, P)) / (2 * h)
    dfdu = (acceleration(v0, u0 + h, theta, s, P) - acceleration(v0, u0 - h, theta, s, P)) / (2 * h)
    assert lin.a == pytest.approx(dfdv, rel=1e-6, abs=1e-8)
    assert lin.b == pytest.approx(dfdu, rel=1e-8)
    # the affine model is exact at the operating point
    assert lin.a * v0 + lin.b * u0 + lin.d == pytest.approx(acceleration(v0, u0, theta, s, P), abs=1e-12)


@pytest.mark.parametrize("v0", [0.0, 0.3, 20.0])
def test_zoh_closed_form_equals_cont2discrete(v0):
    lin = linearise(v0, 0.5, 0.1, 0.6, P)
    ref, fast = discretise_zoh(lin, 0.1), zoh_scalar(lin, 0.1)
    assert (fast.ad, fast.bd, fast.dd) == pytest.approx((ref.ad, ref.bd, ref.dd), rel=1e-12, abs=1e-15)


def test_zoh_is_exact_for_the_affine_model():
    lin = linearise(12.0, 0.4, 0.05, 0.3, P)
    dm = discretise_zoh(lin, 0.1)
    v_start, u = 12.5, 1.2
    sol = solve_ivp(lambda t, v: lin.a * v + lin.b * u + lin.d, (0.0, 0.1), [v_start], rtol=1e-12, atol=1e-12)
    assert dm.ad * v_start + dm.bd * u + dm.dd == pytest.approx(sol.y[0, -1], rel=1e-10)


def test_zoh_with_zero_slope_is_an_integrator():
    from controllers.longitudinal.vehicle_model import AffineModel

    dm = zoh_scalar(AffineModel(a=0.0, b=1.0, d=0.2, v0=0.0, u0=0.0), 0.1)
    assert (dm.ad, dm.bd, dm.dd) == pytest.approx((1.0, 0.1, 0.02))


def test_vehicle_parameters_reject_nonphysical_values():
    with pytest.raises(ParameterError, match="'m' must be a finite number > 0, got 0.0"):
        VehicleParameters(m=0.0)
    with pytest.raises(ParameterError, match="'Cr' must be a finite number >= 0, got -0.1"):
        VehicleParameters(Cr=-0.1)


def _simulate_discrete_lagged(lin, Ts, tau, delay, u_seq):
    """Direct simulation of the two-state (speed, actuator) model with exact ZOH steps."""
    from scipy.linalg import expm

    A = np.array([[lin.a, lin.b], [0.0, -1.0 / tau]])
    B = np.array([0.0, 1.0 / tau])
    M = np.zeros((3, 3))
    M[:2, :2], M[:2, 2] = A * Ts, B * Ts
    Phi = expm(M)
    Ad, Bd = Phi[:2, :2], Phi[:2, 2]
    x, ys = np.zeros(2), []
    for k in range(len(u_seq)):
        ys.append(x[0])
        u_k = u_seq[k - delay] if k >= delay else 0.0
        x = Ad @ x + Bd * u_k
    return np.array(ys)


@pytest.mark.parametrize("tau, delay", [(0.0, 0), (0.0, 2), (0.3, 0), (0.3, 1)])
def test_carima_model_reproduces_the_discretised_plant(tau, delay):
    lin = linearise(15.0, 0.0, 0.0, 0.2, P)
    Ts = 0.1
    structure = ModelStructure(input_delay_steps=delay, actuator_time_constant=tau)
    model = vehicle_carima(lin, Ts, structure)
    assert (model.n, model.m) == structure.orders
    rng = np.random.default_rng(3)
    u = rng.normal(size=40)
    if tau > 0:
        y_ref = _simulate_discrete_lagged(lin, Ts, tau, delay, u)
    else:
        dm = zoh_scalar(lin, Ts)
        y_ref, v = [], 0.0
        for k in range(len(u)):
            y_ref.append(v)
            v = dm.ad * v + dm.bd * (u[k - delay] if k >= delay else 0.0)  # affine term dropped: it is absorbed
        y_ref = np.array(y_ref)
    # run the CARIMA recursion A(z) y = b(z) du from rest
    du = np.diff(np.concatenate([[0.0], u]))
    y = np.zeros(len(u))
    for k in range(len(u) - 1):
        acc = sum(model.b[i] * du[k - i] for i in range(model.m) if k - i >= 0)
        acc -= sum(model.A[i] * y[k + 1 - i] for i in range(1, model.n + 1) if k + 1 - i >= 0)
        y[k + 1] = acc
    np.testing.assert_allclose(y, y_ref, atol=1e-10)


@pytest.mark.parametrize("v, theta, s", [(0.0, 0.0, 0.1), (0.4, 0.1, 0.9), (22.0, -0.2, -0.2)])
def test_closed_form_predictor_equals_the_general_builder(v, theta, s):
    structure = ModelStructure()
    predictor = VehiclePredictor(P, 0.1, structure, ny=20, nu=5)
    assert predictor.closed_form
    y_past, du_past = np.array([v, v - 0.03]), np.zeros(0)
    H, phi = predictor.predict(v, 0.2, theta, s, y_past, du_past)
    pm = PredictionBuilder(*structure.orders, 20, 5).build(vehicle_carima(linearise(v, 0.2, theta, s, P), 0.1))
    np.testing.assert_allclose(H, pm.H, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(phi, pm.P @ du_past - pm.Q @ y_past, rtol=1e-12, atol=1e-12)
