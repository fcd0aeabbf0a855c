"""Condensed prediction and the QP of the lateral MPC, in the absolute steering angles.

Decision variables ``x = [delta_0 .. delta_{Nc-1}, s]``: the road-wheel angles over the control
horizon (``delta_j = delta_{Nc-1}`` for ``j >= Nc``) and one slack ``s >= 0`` shared by all soft
constraints (the MPC toolbox's single ECR slack). ``delta_{-1}`` is the previous command. Absolute
angles rather than increments: with the increments ``G'WG`` is a sum of nearly collinear step
responses, about 70 times worse conditioned (7e5 vs 1e4 for the passenger car at 10 m/s), and the
ADMM iterations of OSQP grow with the conditioning.

Prediction from the estimator's state ``z`` (plant states and disturbances, augmented model
``z' = A z + B delta``): for each output row ``c`` (``Y``, ``psi + d_psi``, ``psidot``) the impulse
response ``h_k = c A^k B`` and step response ``s_m = sum_{k<m} h_k`` give, stacked over
``i = 1..N`` (time-major, the tracked outputs of one step together)::

    y = Psi z + G delta,   Psi[i] = c A^i,
    G[i, l] = h_{i-1-l} (l < Nc-1, l < i),   G[i, Nc-1] = s_{i-Nc+1} (the held last angle)

Cost, with ``e = Psi z - r``, ``W = I_N kron diag(w_Y, w_psi[, w_psidot])``, ``D`` the first
difference (``(D delta)_0 = delta_0``, ``(D delta)_j = delta_j - delta_{j-1}``), ``e_1`` the first
unit vector and ``H_N = diag(1, .., 1, N - Nc + 1)`` (the last angle is applied ``N - Nc + 1`` times)::

    J = |W^(1/2) (G delta + e)|^2 + w_ddelta |D delta - e_1 delta_{-1}|^2
        + w_delta (delta + d_delta 1)' H_N (delta + d_delta 1) + rho s^2 + rho_lin s
      = 1/2 x'Px + q'x + c
    P = 2 blockdiag(G'WG + w_ddelta D'D + w_delta H_N, rho)
    q = [2 (G'W e - w_ddelta delta_{-1} e_1 + w_delta d_delta H_N 1), rho_lin]
    c = e'We + w_ddelta delta_{-1}^2 + w_delta N d_delta^2

The steering level is penalised as the model's effective steering ``delta + d_delta`` (zero at the
steady state of straight driving whatever the steering bias), so a weight on it causes no offset.

Constraints ``l <= A x <= u`` (rows in this order)::

    -delta_max             <= delta_l          <= delta_max                  (Nc, hard)
    -rate Ts + delta_{-1}  <= delta_0          <= rate Ts + delta_{-1}       (1, hard)
    -rate Ts               <= delta_l - delta_{l-1} <= rate Ts               (Nc - 1, hard)
    Y_lo - Psi_Y z         <= G_Y delta + s                                  (N, soft)
                              G_Y delta - s    <= Y_hi - Psi_Y z             (N, soft)
    0                      <= s                                              (1)

Holding the previous angle (``delta = delta_{-1} 1``) with a large ``s`` is always feasible when
``|delta_{-1}| <= delta_max``: the QP never becomes infeasible.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

__all__ = ["CondensedPrediction", "LateralQP", "QPVectors"]


@dataclass(frozen=True, eq=False)
class CondensedPrediction:
    """``y = Psi z + G delta`` for the tracked rows and for ``Y`` alone (module docstring)."""

    Psi: np.ndarray
    G: np.ndarray
    Psi_Y: np.ndarray
    G_Y: np.ndarray

    @classmethod
    def build(cls, A: np.ndarray, B: np.ndarray, rows: np.ndarray, N: int, Nc: int) -> CondensedPrediction:
        """Prediction for the augmented model ``(A, B)``; ``rows`` (n_t, nz) are the tracked outputs.

        Row 0 of ``rows`` must be ``Y`` (the constrained output).
        """
        n_t, nz = rows.shape
        powers = np.empty((N + 1, n_t, nz))  # rows A^i, i = 0..N
        powers[0] = rows
        for i in range(1, N + 1):
            powers[i] = powers[i - 1] @ A
        h = (powers[:N] @ B)[:, :, 0]  # (N, n_t): h_k = c A^k B
        s = np.vstack([np.zeros((1, n_t)), np.cumsum(h, axis=0)])  # (N+1, n_t): s_m
        G = np.zeros((N, Nc, n_t))
        for i in range(1, N + 1):
            for l in range(min(i, Nc - 1)):
                G[i - 1, l] = h[i - 1 - l]
            if i >= Nc:
                G[i - 1, Nc - 1] = s[i - Nc + 1]
        Psi = powers[1:].reshape(N * n_t, nz)
        G = G.transpose(0, 2, 1).reshape(N * n_t, Nc)
        y = slice(0, None, n_t)
        return cls(Psi, G, Psi[y].copy(), G[y].copy())


@dataclass(frozen=True, eq=False)
class QPVectors:
    """``q``, ``l``, ``u`` of one step and the cost constant ``c``."""

    q: np.ndarray
    l: np.ndarray
    u: np.ndarray
    c: float


class LateralQP:
    """Sizes, sparsity patterns and per-step data of the QP (module docstring).

    Parameters
    ----------
    N, Nc : int
        Prediction and control horizons [samples].
    weights : sequence of float
        Output weights of the tracked rows, in the order of the prediction's rows.
    w_ddelta, w_delta : float
        Weights of the steering increment [1/rad^2 per sample] and of the steering angle [1/rad^2].
    rho, rho_lin : float
        Quadratic [1/m^2] and linear [1/m] weight of the slack.
    """

    def __init__(self, N: int, Nc: int, weights, w_ddelta: float, w_delta: float, rho: float, rho_lin: float):
        self.N, self.Nc = N, Nc
        self.n, self.m = Nc + 1, 2 * Nc + 2 * N + 1
        self.n_t = len(weights)
        self.w = np.tile(np.asarray(weights, dtype=float), N)
        self._bounds_key = None
        self.w_ddelta, self.w_delta, self.rho, self.rho_lin = w_ddelta, w_delta, rho, rho_lin
        self.D = np.eye(Nc) - np.eye(Nc, k=-1)
        self._DtD = self.D.T @ self.D
        self._HN = np.eye(Nc)
        self._HN[-1, -1] = N - Nc + 1

    # -- patterns (fixed at the QPSolver's setup) -----------------------------------------------
    def P_sparse(self, pred: CondensedPrediction) -> sp.csc_matrix:
        """``P`` with its fixed pattern: the increment block's upper triangle and the slack entry."""
        Nc = self.Nc
        mask = np.zeros((self.n, self.n), bool)
        mask[:Nc, :Nc] = np.triu(np.ones((Nc, Nc), bool))
        mask[Nc, Nc] = True
        return _sparse(mask, np.triu(self.P(pred)))

    def A_sparse(self, pred: CondensedPrediction) -> sp.csc_matrix:
        """``A`` with its fixed pattern: ``I``, ``D``, the lower-triangular ``G_Y`` twice, the slack column."""
        N, Nc = self.N, self.Nc
        mask = np.zeros((self.m, self.n), bool)
        mask[:Nc, :Nc] = np.eye(Nc, dtype=bool)
        mask[Nc:2 * Nc, :Nc] = self.D != 0
        gy = np.arange(N)[:, None] >= np.arange(Nc)[None, :]  # Y_{i+1} depends on delta_l, l <= i
        mask[2 * Nc:2 * Nc + N, :Nc] = gy
        mask[2 * Nc + N:2 * Nc + 2 * N, :Nc] = gy
        mask[2 * Nc:, Nc] = True
        return _sparse(mask, self.A(pred))

    # -- matrices (change with the model) --------------------------------------------------------
    def P(self, pred: CondensedPrediction) -> np.ndarray:
        """Dense ``P`` (n, n) for a prediction."""
        Nc = self.Nc
        H = pred.G.T @ (self.w[:, None] * pred.G) + self.w_ddelta * self._DtD + self.w_delta * self._HN
        P = np.zeros((self.n, self.n))
        P[:Nc, :Nc] = 2.0 * H
        P[Nc, Nc] = 2.0 * self.rho
        return P

    def A(self, pred: CondensedPrediction) -> np.ndarray:
        """Dense constraint matrix (m, n) for a prediction."""
        N, Nc = self.N, self.Nc
        A = np.zeros((self.m, self.n))
        A[:Nc, :Nc] = np.eye(Nc)
        A[Nc:2 * Nc, :Nc] = self.D
        A[2 * Nc:2 * Nc + N, :Nc] = pred.G_Y
        A[2 * Nc + N:2 * Nc + 2 * N, :Nc] = pred.G_Y
        A[2 * Nc:2 * Nc + N, Nc] = 1.0
        A[2 * Nc + N:2 * Nc + 2 * N, Nc] = -1.0
        A[-1, Nc] = 1.0
        return A

    def GtW(self, pred: CondensedPrediction) -> np.ndarray:
        return pred.G.T * self.w[None, :]

    # -- vectors (every step) --------------------------------------------------------------------
    def vectors(self, pred: CondensedPrediction, GtW: np.ndarray, z: np.ndarray, delta_prev: float,
                r: np.ndarray, Y_lo: np.ndarray, Y_hi: np.ndarray, ddelta_max: float,
                delta_max: float, d_delta: float = 0.0) -> QPVectors:
        """The step's ``q, l, u`` and ``c``; ``r`` is the stacked reference (like ``y``)."""
        Nc, N = self.Nc, self.N
        free = pred.Psi @ z  # free response of the tracked outputs; Y is the first of each step
        e = free - r
        q = np.empty(self.n)
        q[:Nc] = 2.0 * (GtW @ e)
        q[0] -= 2.0 * self.w_ddelta * delta_prev
        q[Nc] = self.rho_lin
        c = float(e @ (self.w * e)) + self.w_ddelta * delta_prev**2
        if self.w_delta:
            q[:Nc] += 2.0 * self.w_delta * d_delta * self._HN.diagonal()
            c += self.w_delta * N * d_delta**2
        Y_free = free[:: self.n_t]
        l, u = self._l_template(delta_max, ddelta_max)
        l[Nc] += delta_prev
        u[Nc] += delta_prev
        l[2 * Nc:2 * Nc + N] = Y_lo - Y_free
        u[2 * Nc + N:2 * Nc + 2 * N] = Y_hi - Y_free
        return QPVectors(q, l, u, c)

    def _l_template(self, delta_max: float, ddelta_max: float) -> tuple[np.ndarray, np.ndarray]:
        key = (delta_max, ddelta_max)
        if self._bounds_key != key:
            Nc, N = self.Nc, self.N
            l, u = np.empty(self.m), np.empty(self.m)
            l[:Nc], u[:Nc] = -delta_max, delta_max
            l[Nc:2 * Nc], u[Nc:2 * Nc] = -ddelta_max, ddelta_max
            l[2 * Nc:2 * Nc + N], u[2 * Nc:2 * Nc + N] = 0.0, np.inf
            l[2 * Nc + N:2 * Nc + 2 * N], u[2 * Nc + N:2 * Nc + 2 * N] = -np.inf, 0.0
            l[-1], u[-1] = 0.0, np.inf
            self._bounds, self._bounds_key = (l, u), key
        l, u = self._bounds
        return l.copy(), u.copy()


def _sparse(mask: np.ndarray, dense: np.ndarray) -> sp.csc_matrix:
    """CSC matrix with an entry (explicit, even if zero) exactly where ``mask`` is true."""
    if np.any(dense[~mask]):
        raise ValueError("matrix has nonzero entries outside its structural pattern")
    cols, rows = np.nonzero(mask.T)  # column-major, as CSC stores it
    indptr = np.concatenate([[0], np.cumsum(mask.sum(axis=0))])
    return sp.csc_matrix((dense[rows, cols], rows, indptr), shape=mask.shape)
