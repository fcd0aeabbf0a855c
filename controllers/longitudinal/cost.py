"""The quadratic cost (8) of paper 1 as ``J(x) = x^T S x + x^T f + c`` (eqs 6 and 9).

Decision variable ``x = [du_k .. du_{k+nu-1}]`` [m/s^2]; prediction ``y = H x + phi`` [m/s] (see
:mod:`controllers.longitudinal.carima`); reference ``r`` over the horizon [m/s]; current speed ``v_k``; last
applied input ``u_{k-1}``. Fixed matrices: ``E`` (nu x nu) lower-triangular ones, so that the
future inputs are ``u = L u_{k-1} + E x``; ``L`` a column of ``nu`` ones; ``D = I - (ones on the
sub-diagonal)`` (ny x ny), so that ``D y - e_1 v_k`` are the speed increments over the horizon.

Corrected form (default; ``W2`` on the speed increment, ``W3`` on the absolute input)
----------------------------------------------------------------------------------------

.. math::

    J = W_1 |r - y|^2 + W_2 |D y - e_1 v_k|^2 + W_3 |L u_{k-1} + E x|^2 + W_4 |x|^2

    S = W_1 H^T H + W_2 H^T D^T D H + W_3 E^T E + W_4 I

    f = 2 [ W_1 H^T (\\varphi - r) + W_2 H^T D^T (D \\varphi - e_1 v_k) + W_3 E^T L u_{k-1} ]

    c = W_1 |r - \\varphi|^2 + W_2 |D \\varphi - e_1 v_k|^2 + W_3 n_u u_{k-1}^2

Paper form (the literal eq 9, with the sign of its ``Q`` term fixed)
-------------------------------------------------------------------

.. math::

    S_p = (W_1 + W_2) H^T H + (W_3 + W_4) I

    f_p = 2 [ (W_1 + W_2) H^T \\varphi - W_1 H^T r + W_3 \\Delta u_{hist} ]

with ``Delta u_hist = [du_{k-1}, .., du_{k-nu}]`` (our reading of the paper's
``Delta u_{k-1}`` arrow-vector: the ``nu`` most recent past increments, the only reading that gives
the term the size of ``x``). This ``S_p, f_p`` is exactly the expansion of

.. math::

    J_p = W_1 |r - y|^2 + W_2 |y|^2 + W_3 |x + \\Delta u_{hist}|^2 + W_4 |x|^2,
    \\qquad c_p = W_1 |r - \\varphi|^2 + W_2 |\\varphi|^2 + W_3 |\\Delta u_{hist}|^2

(the paper prints ``c = 0``), i.e. ``W2`` penalises the speed itself (the steady speed becomes
``W1 / (W1 + W2) v_r``) and ``W3`` a sum of future and past increments.

For OSQP (``1/2 x^T P x + q^T x``): ``P = 2 S``, ``q = f``; the constant ``c`` is added back when
reporting ``J``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from controllers.errors import ShapeError

__all__ = ["CostBuilder", "CostForm", "QuadraticCost"]

CostForm = Literal["corrected", "paper"]


@dataclass(frozen=True, eq=False)
class QuadraticCost:
    """``J(x) = x^T S x + x^T f + c``; ``S`` (nu, nu) symmetric, ``f`` (nu,), ``c`` scalar."""

    S: np.ndarray
    f: np.ndarray
    c: float

    def value(self, x) -> float:
        """``J(x)`` at ``x`` of shape (nu,)."""
        x = np.asarray(x, dtype=float)
        return float(x @ self.S @ x + x @ self.f + self.c)


def _check(name: str, array: np.ndarray, shape: tuple[int, ...]) -> None:
    if array.shape != shape:
        raise ShapeError(f"{name} must have shape {shape}, got {array.shape}")


def _weights(W: Sequence[float]) -> Sequence[float]:
    if len(W) != 4:
        raise ShapeError(f"W must have 4 weights (W1..W4), got {len(W)}")
    if not (W[0] >= 0 and W[1] >= 0 and W[2] >= 0 and W[3] >= 0):
        raise ValueError(f"weights must be >= 0, got {tuple(W)}")
    return W


class CostBuilder:
    r"""Builds :class:`QuadraticCost` for horizons ``(ny, nu)``; the fixed matrices are precomputed.

    Both cost forms are sums of squares of residuals affine in ``x``, ``J(x) = |Z [x; 1]|^2``,
    with the stacked residual matrix ((2 ny + 2 nu) x (nu + 1)); for the corrected form

    .. math::

        Z = \begin{bmatrix}
            \sqrt{W_1} [H, \; \varphi - r] \\
            \sqrt{W_2} [D H, \; D\varphi - e_1 v_k] \\
            \sqrt{W_3} [E, \; L u_{k-1}] \\
            \sqrt{W_4} [I, \; 0]
        \end{bmatrix},

    and for the paper form the rows ``sqrt(W2) [H, phi]``, ``sqrt(W3) [I, Delta u_hist]`` replace the
    second and third blocks. Then ``G = Z^T Z`` holds everything: ``S = G[:nu, :nu]``,
    ``f = 2 G[:nu, nu]``, ``c = G[nu, nu]``, which are the formulas of the module docstring
    multiplied out. One Gram product instead of a dozen matrix products keeps the per-step
    cost low; ``Z`` itself is what a least-squares solver (or cvxpy's ``sum_squares``) takes.

    Parameters
    ----------
    ny, nu : int
        Prediction and input horizons, ``1 <= nu <= ny``.
    """

    def __init__(self, ny: int, nu: int):
        if not 1 <= nu <= ny:
            raise ValueError(f"horizons must satisfy 1 <= nu <= ny, got ny={ny}, nu={nu}")
        self.ny, self.nu = ny, nu
        self.E = np.tril(np.ones((nu, nu)))
        self.L = np.ones(nu)
        self.D = np.eye(ny) - np.eye(ny, k=-1)
        self._Z = np.zeros((2 * ny + 2 * nu, nu + 1))
        self._Zp = np.zeros((2 * ny + 2 * nu, nu + 1))
        self._eye = np.eye(nu)
        # The blocks that depend only on W are rewritten only when W changes.
        self._Z_W: tuple | None = None
        self._Zp_W: tuple | None = None
        self._Z_s = self._Zp_s = (0.0, 0.0, 0.0, 0.0)

    def _check_prediction(self, H, phi, r) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        H, phi, r = np.asarray(H, dtype=float), np.asarray(phi, dtype=float), np.asarray(r, dtype=float)
        _check("H", H, (self.ny, self.nu))
        _check("phi", phi, (self.ny,))
        _check("r", r, (self.ny,))
        return H, phi, r

    def corrected_residual(self, H, phi, r, v_k: float, u_prev: float, W: Sequence[float]) -> np.ndarray:
        """The stacked residual ``Z`` of the corrected cost (8), so that ``J(x) = |Z [x; 1]|^2``.

        Parameters
        ----------
        H : ndarray, shape (ny, nu)
            Forced-response matrix [m/s per m/s^2].
        phi : ndarray, shape (ny,)
            Free response [m/s].
        r : ndarray, shape (ny,)
            Reference over the horizon [m/s].
        v_k : float
            Current speed [m/s].
        u_prev : float
            Last applied input ``u_{k-1}`` [m/s^2].
        W : sequence of 4 floats
            Weights ``W1..W4`` (>= 0).

        Returns
        -------
        ndarray, shape (2 ny + 2 nu, nu + 1)
            A view of an internal buffer, overwritten by the next call.
        """
        H, phi, r = self._check_prediction(H, phi, r)
        ny, nu, Z = self.ny, self.nu, self._Z
        W = tuple(W)
        if W != self._Z_W:
            self._Z_s = s1, s2, s3, s4 = tuple(math.sqrt(w) for w in _weights(W))
            np.multiply(self.E, s3, out=Z[2 * ny : 2 * ny + nu, :nu])
            np.multiply(self._eye, s4, out=Z[2 * ny + nu :, :nu])
            self._Z_W = W
        s1, s2, s3, _ = self._Z_s
        np.multiply(H, s1, out=Z[:ny, :nu])
        np.subtract(phi, r, out=Z[:ny, nu])
        Z[:ny, nu] *= s1
        B = Z[ny : 2 * ny]
        B[0, :nu] = H[0]
        np.subtract(H[1:], H[:-1], out=B[1:, :nu])
        B[0, nu] = phi[0] - v_k
        np.subtract(phi[1:], phi[:-1], out=B[1:, nu])
        B *= s2
        Z[2 * ny : 2 * ny + nu, nu] = s3 * u_prev
        return Z

    def paper_residual(self, H, phi, r, du_hist, W: Sequence[float]) -> np.ndarray:
        """The stacked residual of the paper form (class docstring); arguments as :meth:`paper`."""
        H, phi, r = self._check_prediction(H, phi, r)
        du_hist = np.asarray(du_hist, dtype=float)
        _check("du_hist", du_hist, (self.nu,))
        ny, nu, Z = self.ny, self.nu, self._Zp
        W = tuple(W)
        if W != self._Zp_W:
            self._Zp_s = s1, s2, s3, s4 = tuple(math.sqrt(w) for w in _weights(W))
            np.multiply(self._eye, s3, out=Z[2 * ny : 2 * ny + nu, :nu])
            np.multiply(self._eye, s4, out=Z[2 * ny + nu :, :nu])
            self._Zp_W = W
        s1, s2, s3, _ = self._Zp_s
        np.multiply(H, s1, out=Z[:ny, :nu])
        np.subtract(phi, r, out=Z[:ny, nu])
        Z[:ny, nu] *= s1
        np.multiply(H, s2, out=Z[ny : 2 * ny, :nu])
        np.multiply(phi, s2, out=Z[ny : 2 * ny, nu])
        np.multiply(du_hist, s3, out=Z[2 * ny : 2 * ny + nu, nu])
        return Z

    def _quadratic(self, Z: np.ndarray) -> QuadraticCost:
        G = Z.T.dot(Z)  # the same BLAS product as Z.T @ Z, with less call overhead
        nu = self.nu
        return QuadraticCost(S=G[:nu, :nu], f=2.0 * G[:nu, nu], c=float(G[nu, nu]))

    def corrected(self, H, phi, r, v_k: float, u_prev: float, W: Sequence[float]) -> QuadraticCost:
        """Corrected cost (8): ``S, f, c`` of the module docstring (arguments as
        :meth:`corrected_residual`)."""
        return self._quadratic(self.corrected_residual(H, phi, r, v_k, u_prev, W))

    def paper(self, H, phi, r, du_hist, W: Sequence[float]) -> QuadraticCost:
        """The paper's literal eq 9 (``Q`` sign fixed) and the constant ``c_p`` that completes it.

        Parameters
        ----------
        H, phi, r
            As in :meth:`corrected_residual`.
        du_hist : ndarray, shape (nu,)
            ``[du_{k-1}, .., du_{k-nu}]``, most recent first [m/s^2].
        W : sequence of 4 floats
            Weights ``W1..W4``.
        """
        return self._quadratic(self.paper_residual(H, phi, r, du_hist, W))
