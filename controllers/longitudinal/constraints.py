"""Input and input-rate bounds over the input horizon (paper 1, eqs 10-11) as ``l <= A x <= u``.

With ``x = [du_k .. du_{k+nu-1}]`` and the future inputs ``u = L u_{k-1} + E x`` (``E`` lower-
triangular ones, ``L`` ones), eq 10 (``u_min <= u_j <= u_max``, ``du_min <= du_j <= du_max`` for
every step of the input horizon) reads

.. math::

    \\begin{bmatrix} du_{min} L \\\\ (u_{min} - u_{k-1}) L \\end{bmatrix}
    \\le \\begin{bmatrix} I \\\\ E \\end{bmatrix} x \\le
    \\begin{bmatrix} du_{max} L \\\\ (u_{max} - u_{k-1}) L \\end{bmatrix}.

``A`` is constant: only ``l`` and ``u`` change with ``u_{k-1}``. The paper's one-sided form (eq 11)
``M x <= d_0 + d_1 u_{k-1}`` with ``M = [C; C E]``, ``C = [I; -I]`` is available from
:meth:`InputConstraints.one_sided` (same feasible set, twice the rows).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from controllers.base import ParameterError, check_ranges
from controllers.ranges import ranged

__all__ = ["InputBounds", "InputConstraints"]


@dataclass(frozen=True)
class InputBounds:
    """Bounds on the input ``u`` [m/s^2] and on its increment per sample ``du`` [m/s^2].

    ``du_min <= 0 <= du_max`` is required: holding the input (``du = 0``) must be feasible, which is
    what makes a held plan a safe fallback.
    """

    u_min: float = ranged(-4.0, "[-inf, inf)")  # -inf: no lower bound
    u_max: float = ranged(3.0, "(-inf, inf]")
    du_min: float = ranged(-0.25, "[-inf, 0]", why="holding u must be feasible: du = 0")
    du_max: float = ranged(0.25, "[0, inf]", why="holding u must be feasible: du = 0")

    def __post_init__(self):
        check_ranges(self)
        if not self.u_min < self.u_max:
            raise ParameterError(f"u_min ({self.u_min}) must be below u_max ({self.u_max})", ("u_min", "u_max"))
        if not self.du_min < self.du_max:
            raise ParameterError(f"du_min ({self.du_min}) must be below du_max ({self.du_max})", ("du_min", "du_max"))


class InputConstraints:
    """Constraint matrix and bounds of eq 11 for an input horizon ``nu``.

    Attributes
    ----------
    A : scipy.sparse.csc_matrix, shape (2 nu, nu)
        ``[I; E]``; constant.
    """

    def __init__(self, bounds: InputBounds, nu: int):
        if nu < 1:
            raise ValueError(f"input horizon nu must be >= 1, got {nu}")
        self.bounds_ = bounds
        self.nu = nu
        self.E = np.tril(np.ones((nu, nu)))
        self.A = sp.csc_matrix(np.vstack([np.eye(nu), self.E]))
        b = bounds
        # [l; u] at u_prev = 0, and how it moves with u_prev: one vector operation per step.
        self._lu0 = np.concatenate([np.full(nu, b.du_min), np.full(nu, b.u_min),
                                    np.full(nu, b.du_max), np.full(nu, b.u_max)])
        self._slope = np.tile(np.concatenate([np.zeros(nu), np.ones(nu)]), 2)

    def bounds(self, u_prev: float) -> tuple[np.ndarray, np.ndarray]:
        """``(l, u)`` for the last applied input ``u_prev`` [m/s^2]; shapes (2 nu,)."""
        lu = self._lu0 - u_prev * self._slope
        m = 2 * self.nu
        return lu[:m], lu[m:]

    def one_sided(self, u_prev: float) -> tuple[np.ndarray, np.ndarray]:
        """The paper's eq 11 ``M x <= d`` (dense ``M`` of shape (4 nu, nu)), for checks and docs."""
        nu, b = self.nu, self.bounds_
        eye = np.eye(nu)
        C = np.vstack([eye, -eye])
        M = np.vstack([C, C @ self.E])
        ones = np.ones(nu)
        d_du = np.concatenate([b.du_max * ones, -b.du_min * ones])
        d_u = np.concatenate([b.u_max * ones, -b.u_min * ones])
        d = np.concatenate([d_du, d_u - (C @ ones) * u_prev])
        return M, d
