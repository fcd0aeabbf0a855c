"""Offset-free estimator: augmented model, detectability, steady-state Kalman gain, convergence."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import solve_discrete_are

from controllers.lateral.bicycle_model import PARAMETER_SETS, discretise, road_frame_matrices
from controllers.lateral.estimator import (
    C_MEAS,
    KalmanCovariances,
    augment,
    detectable,
    kalman_gain,
)

SETS = [("small_car", 1.0), ("small_car", 3.0), ("passenger_car", 10.0), ("passenger_car", 20.0)]


def model(name, vx):
    return discretise(*road_frame_matrices(PARAMETER_SETS[name], vx), 0.1)


@pytest.mark.parametrize("name, vx", SETS)
def test_augmented_model_structure(name, vx):
    Ad, Bd = model(name, vx)
    aug = augment(Ad, Bd, "steering_and_heading")
    assert (aug.nz, aug.steering, aug.heading) == (6, 4, 5)
    np.testing.assert_array_equal(aug.A[:4, :4], Ad)
    np.testing.assert_array_equal(aug.A[:4, 4], Bd[:, 0])  # the steering bias enters like delta
    np.testing.assert_array_equal(aug.A[4:, 4:], np.eye(2))  # integrated white noise
    np.testing.assert_array_equal(aug.C, [[1, 0, 0, 0, 0, 0], [0, 0, 1, 0, 0, 1]])
    heading = augment(Ad, Bd, "heading")
    assert (heading.nz, heading.steering, heading.heading) == (5, None, 4)


@pytest.mark.parametrize("name, vx", SETS)
def test_detectability_decides_which_disturbances_can_be_estimated(name, vx):
    Ad, Bd = model(name, vx)
    assert detectable(augment(Ad, Bd, "steering_and_heading").A, augment(Ad, Bd, "steering_and_heading").C)
    assert detectable(augment(Ad, Bd, "heading").A, augment(Ad, Bd, "heading").C)
    # an integrating output disturbance on Y cannot be told from the Y integrator
    A = np.eye(5)
    A[:4, :4] = Ad
    C = np.hstack([C_MEAS, [[1.0], [0.0]]])
    assert not detectable(A, C)
    # and neither can one on each measured output (the MPC toolbox's literal default)
    A = np.eye(6)
    A[:4, :4] = Ad
    assert not detectable(A, np.hstack([C_MEAS, np.eye(2)]))


@pytest.mark.parametrize("name, vx", SETS)
def test_kalman_gain_solves_the_filter_riccati_equation(name, vx):
    aug = augment(*model(name, vx), "steering_and_heading")
    cov = KalmanCovariances()
    M = kalman_gain(aug, cov)
    assert M.shape == (6, 2)
    # the a-priori covariance P of the filter DARE, recovered from the gain's definition
    Q = np.diag([cov.q_state] * 4 + [cov.q_steering, cov.q_heading])
    R = np.diag([cov.r_Y, cov.r_psi])
    P = solve_discrete_are(aug.A.T, aug.C.T, Q, R)
    residual = aug.A @ P @ aug.A.T - aug.A @ P @ aug.C.T @ np.linalg.solve(aug.C @ P @ aug.C.T + R,
                                                                            aug.C @ P @ aug.A.T) + Q - P
    assert np.abs(residual).max() < 1e-9 * max(1.0, np.abs(P).max())
    np.testing.assert_allclose(M, P @ aug.C.T @ np.linalg.inv(aug.C @ P @ aug.C.T + R), rtol=1e-9, atol=1e-12)
    error_dynamics = (np.eye(6) - M @ aug.C) @ aug.A
    assert np.abs(np.linalg.eigvals(error_dynamics)).max() < 1.0


def test_undetectable_model_is_rejected():
    Ad, Bd = model("small_car", 1.0)
    aug = augment(Ad, Bd, "steering_and_heading")
    bad = type(aug)(aug.A, aug.B, np.zeros_like(aug.C), aug.steering, aug.heading)
    with pytest.raises(ValueError, match="not detectable"):
        kalman_gain(bad, KalmanCovariances())
    with pytest.raises(ValueError, match="'r_Y' must be a finite number > 0"):
        KalmanCovariances(r_Y=0.0)


@pytest.mark.parametrize("name, vx", SETS)
def test_estimator_recovers_a_steering_bias_and_a_heading_offset(name, vx):
    Ad, Bd = model(name, vx)
    aug = augment(Ad, Bd, "steering_and_heading")
    M = kalman_gain(aug, KalmanCovariances())
    F, Fb = (np.eye(6) - M @ aug.C) @ aug.A, ((np.eye(6) - M @ aug.C) @ aug.B)[:, 0]
    bias, psi_offset = 0.01, 0.02  # rad: a steering bias and a heading-sensor offset
    rng = np.random.default_rng(0)
    x, z = np.zeros(4), np.zeros(6)
    for k in range(600):
        u = 0.02 * np.sin(0.3 * k) + 0.005 * rng.standard_normal()
        x = Ad @ x + Bd[:, 0] * (u + bias)
        y = C_MEAS @ x + [0.0, psi_offset]
        z = F @ z + Fb * u + M @ y
    assert z[4] == pytest.approx(bias, abs=2e-4)
    assert z[5] == pytest.approx(psi_offset, abs=2e-4)
    np.testing.assert_allclose(z[:4], x, atol=1e-3)
