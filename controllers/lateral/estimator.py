"""Offset-free state estimator of the lateral MPC (paper 2, section 3: the MPC-toolbox estimator).

Augmented model (discrete, per operating speed), plant state ``x = [Y, ydot, psi, psidot]``,
measured outputs ``y_m = [Y, psi]``, disturbance states ``d``, each integrated white noise::

    x[k+1] = Ad x[k] + Bd (delta[k] + d_delta[k]) + w_x[k]
    d[k+1] = d[k] + w_d[k]
    y_m[k] = C x[k] + Cd d[k] + v[k],      C = [[1, 0, 0, 0], [0, 0, 1, 0]]

with white ``w_x ~ N(0, q_state I)``, ``w_d ~ N(0, diag(q_d))`` and measurement noise
``v ~ N(0, diag(r_Y, r_psi))``. Disturbance channels:

- ``steering_and_heading`` (default): an unmeasured *input* disturbance ``d_delta`` at the steering
  (a steering bias; paper eqs 16-17, ``B_pd C_id``) and an *output* disturbance ``d_psi`` on the
  measured heading (eqs 22-23). Two disturbances for two measured outputs, detectable: offset-free
  ``Y`` tracking for a constant disturbance of any kind (side force, road bank, steering bias,
  model error).
- ``heading``: the MPC toolbox's literal default, integrated white noise on each measured output,
  keeping only those that leave the augmented model detectable: ``d_psi`` only, because an output
  disturbance on ``Y`` cannot be told from the ``Y`` integrator (``rank [[A - I, 0], [C, Cd]] <
  n + nd``). With an integrating plant, output disturbances alone cannot explain a constant
  disturbance that needs a constant steering angle, so this model does not remove the offset
  (kept for comparison).

Filter (current estimator, as the MPC toolbox): with ``P`` the stabilising solution of the
filter DARE (:func:`scipy.linalg.solve_discrete_are` on the dual system),
``M = P C_a' (C_a P C_a' + R)^-1`` and::

    z[k|k-1] = A_a z[k-1|k-1] + B_a delta[k-1]
    z[k|k]   = z[k|k-1] + M (y_m[k] - C_a z[k|k-1])

so the MPC starts from ``z[k|k]``, which already uses the measurement of step ``k``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from scipy.linalg import solve_discrete_are

from controllers.base import check_ranges
from controllers.ranges import ranged

__all__ = ["AugmentedModel", "DisturbanceModel", "KalmanCovariances", "augment", "detectable", "kalman_gain"]

DisturbanceModel = Literal["steering_and_heading", "heading"]
#: Measured-output matrix: Y and psi of [Y, ydot, psi, psidot].
C_MEAS = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]])


@dataclass(frozen=True)
class KalmanCovariances:
    """Noise covariances of the augmented model (per sample).

    Attributes
    ----------
    q_state : float
        Variance of the white process noise on each plant state (units of that state squared).
    q_steering : float
        Variance of the per-sample increment of the steering-bias disturbance [rad^2].
    q_heading : float
        Variance of the per-sample increment of the heading output disturbance [rad^2].
    r_Y, r_psi : float
        Measurement-noise variances of ``Y`` [m^2] and ``psi`` [rad^2].
    """

    q_state: float = ranged(1e-8, "> 0")
    q_steering: float = ranged(1e-6, "> 0")
    q_heading: float = ranged(1e-6, "> 0")
    r_Y: float = ranged(1e-4, "> 0")
    r_psi: float = ranged(1e-4, "> 0")

    def __post_init__(self):
        check_ranges(self)


@dataclass(frozen=True, eq=False)
class AugmentedModel:
    """``z = [x (4), d]``: ``A`` (nz, nz), ``B`` (nz, 1), ``C`` (2, nz), and where ``d`` acts.

    ``steering`` / ``heading`` are the indices of ``d_delta`` / ``d_psi`` in ``z`` (None if absent).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    steering: int | None
    heading: int | None

    @property
    def nz(self) -> int:
        return self.A.shape[0]


def augment(Ad: np.ndarray, Bd: np.ndarray, channels: DisturbanceModel) -> AugmentedModel:
    """The augmented model of the module docstring for the plant ``(Ad, Bd)``."""
    if channels not in ("steering_and_heading", "heading"):
        raise ValueError(f"unknown disturbance model {channels!r}")
    n = Ad.shape[0]
    steering = n if channels == "steering_and_heading" else None
    heading = n + (1 if steering is not None else 0)
    nz = heading + 1
    A = np.eye(nz)
    A[:n, :n] = Ad
    if steering is not None:
        A[:n, steering] = Bd[:, 0]
    B = np.zeros((nz, 1))
    B[:n] = Bd
    C = np.zeros((2, nz))
    C[:, :n] = C_MEAS
    C[1, heading] = 1.0
    return AugmentedModel(A, B, C, steering, heading)


def detectable(A: np.ndarray, C: np.ndarray, tol: float = 1e-9) -> bool:
    """PBH test: every mode with ``|lambda| >= 1`` is observable from ``C``."""
    n = A.shape[0]
    for lam in np.linalg.eigvals(A):
        if abs(lam) >= 1.0 - tol:
            M = np.vstack([lam * np.eye(n) - A, C])
            if np.linalg.matrix_rank(M, tol=1e-8 * max(1.0, np.abs(M).max())) < n:
                return False
    return True


def kalman_gain(model: AugmentedModel, cov: KalmanCovariances) -> np.ndarray:
    """Steady-state filter gain ``M`` (nz, 2) of the current estimator (module docstring)."""
    if not detectable(model.A, model.C):
        raise ValueError("the augmented model is not detectable: no steady-state Kalman filter exists")
    q = np.full(model.nz, cov.q_state)
    if model.steering is not None:
        q[model.steering] = cov.q_steering
    q[model.heading] = cov.q_heading
    Q = np.diag(q)
    R = np.diag([cov.r_Y, cov.r_psi])
    P = solve_discrete_are(model.A.T, model.C.T, Q, R)
    S = model.C @ P @ model.C.T + R
    return np.linalg.solve(S, model.C @ P).T
