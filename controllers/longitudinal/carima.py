"""CARIMA model and its multi-step prediction matrices (paper 1, eqs 3-5 and 7).

Model
-----
A discrete transfer function ``y = b(z) / a(z) u`` driven by a constant (or integrated white)
disturbance is written in CARIMA form with the difference operator ``Delta = 1 - z^-1`` (the
paper's ``Delta`` is this operator, not the sampling interval):

.. math::

    A(z) y_k = b(z) \\Delta u_k, \\qquad A(z) = a(z)(1 - z^{-1}) = 1 + A_1 z^{-1} + \\dots + A_n z^{-n},
    \\qquad b(z) = b_1 z^{-1} + \\dots + b_m z^{-m},

i.e. the one-step recursion (eq 5)

.. math::

    y_{k+1} = -A_1 y_k - \\dots - A_n y_{k-n+1} + b_1 \\Delta u_k + \\dots + b_m \\Delta u_{k-m+1}.

Affine term. The linearised vehicle model is affine, ``a(z) y_k = b(z) u_k + d``, with a constant
``d`` (the linearisation offset; also any constant disturbance such as an unmodelled grade).
Multiplying by ``Delta`` removes it, ``Delta d = 0``, so it does not appear in the CARIMA form: it
is absorbed by the integrator, and its effect enters the prediction through the measured past
output increments. This is what gives offset-free tracking without an explicit disturbance
estimate. It is exact when the model is the same at ``k`` and ``k-1``; with re-linearisation every
step the current model is applied to the last measured increment, which is the usual GPC practice.

Prediction
----------
Stacking the recursion for ``j = 1..ny`` gives ``C_A y_fut + H_A y_past = C_b du_fut + H_b du_past``
with

- ``y_fut = [y_{k+1} .. y_{k+ny}]``, ``du_fut = [du_k .. du_{k+nu-1}]`` (``du = 0`` after ``nu``),
- ``y_past = [y_k, y_{k-1}, .., y_{k-n+1}]`` (length ``n``, the order of ``A``),
- ``du_past = [du_{k-1}, .., du_{k-m+1}]`` (length ``m - 1``),
- ``C_A`` (ny x ny) lower-triangular Toeplitz, first column ``[1, A_1, .., A_n, 0, ..]``,
- ``C_b`` (ny x nu) lower-triangular Toeplitz, first column ``[b_1, .., b_m, 0, ..]``,
- ``H_A[j, q] = A_{j+q+1}`` (ny x n) and ``H_b[j, p] = b_{j+p+2}`` (ny x (m-1)), 0-based ``j, q, p``,
  zero where the index exceeds the order.

Hence (eq 7 with the sign of the ``Q`` term as derived; the paper prints ``+ Q``)

.. math::

    y_{fut} = H \\, du_{fut} + \\varphi, \\quad \\varphi = P\\, du_{past} - Q\\, y_{past},
    \\quad H = C_A^{-1} C_b, \\; P = C_A^{-1} H_b, \\; Q = C_A^{-1} H_A .
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from controllers.errors import ShapeError

__all__ = [
    "CarimaModel",
    "PredictionBuilder",
    "PredictionMatrices",
    "free_response",
    "integrate",
    "prediction_matrices",
    "stacked_matrices",
]


def _vector(name: str, value, min_length: int) -> np.ndarray:
    array = np.asarray(value, dtype=float)
    if array.ndim != 1 or array.size < min_length:
        raise ShapeError(f"{name} must be a 1-D array of length >= {min_length}, got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite, got {array}")
    return array


def integrate(a) -> np.ndarray:
    """Coefficients of ``A(z) = a(z) (1 - z^-1)`` from those of ``a(z) = [1, a_1, .., a_na]``."""
    a = _vector("a", a, 1)
    return np.convolve(a, [1.0, -1.0])


@dataclass(frozen=True, eq=False)
class CarimaModel:
    """``A(z) y_k = b(z) du_k`` with ``A = [1, A_1, .., A_n]`` and ``b = [b_1, .., b_m]``.

    Attributes
    ----------
    A : ndarray, shape (n + 1,)
        Monic denominator including the integrator (``A[0] == 1``).
    b : ndarray, shape (m,)
        Numerator coefficients of ``z^-1 .. z^-m`` (``b(z)`` has no ``z^0`` term: the model is
        strictly proper, ``du_k`` acts on ``y_{k+1}`` first).
    """

    A: np.ndarray
    b: np.ndarray

    def __post_init__(self):
        A = _vector("A", self.A, 1)
        b = _vector("b", self.b, 1)
        if A[0] != 1.0:
            raise ValueError(f"A must be monic (A[0] == 1), got A[0] = {A[0]}")
        A.flags.writeable = False
        b.flags.writeable = False
        object.__setattr__(self, "A", A)
        object.__setattr__(self, "b", b)

    @classmethod
    def from_transfer_function(cls, a, b) -> CarimaModel:
        """Build from ``a(z) = [1, a_1, ..]`` (without integrator) and ``b(z) = [b_1, ..]``."""
        return cls(A=integrate(a), b=b)

    @property
    def n(self) -> int:
        """Order of ``A(z)`` (= length of ``y_past``)."""
        return self.A.size - 1

    @property
    def m(self) -> int:
        """Order of ``b(z)`` (``du_past`` has length ``m - 1``)."""
        return self.b.size


@dataclass(frozen=True, eq=False)
class PredictionMatrices:
    """``y_fut = H du_fut + P du_past - Q y_past``; shapes (ny, nu), (ny, m-1), (ny, n)."""

    H: np.ndarray
    P: np.ndarray
    Q: np.ndarray


def _check_horizons(ny: int, nu: int) -> None:
    if isinstance(ny, bool) or not isinstance(ny, (int, np.integer)) or ny < 1:
        raise ValueError(f"prediction horizon ny must be an integer >= 1, got {ny!r}")
    if isinstance(nu, bool) or not isinstance(nu, (int, np.integer)) or not 1 <= nu <= ny:
        raise ValueError(f"input horizon nu must be an integer in [1, ny={ny}], got {nu!r}")


class PredictionBuilder:
    """Prediction matrices for fixed orders ``(n, m)`` and horizons ``(ny, nu)``, built fast.

    All index patterns are computed once; :meth:`build` then costs a few gathers and one
    :func:`scipy.signal.lfilter` call, which applies ``C_A^{-1}`` (a lower-triangular Toeplitz
    matrix is a causal IIR filter with denominator ``A(z)``) to ``[C_b e_1 | H_b | H_A]`` at once.
    ``H`` is Toeplitz, so its columns are shifted copies of ``h = C_A^{-1} C_b e_1`` (the step
    response of ``b(z) / a(z)``).

    Parameters
    ----------
    n, m : int
        Orders of ``A(z)`` (>= 0) and ``b(z)`` (>= 1).
    ny, nu : int
        Prediction and input horizons, ``1 <= nu <= ny``.
    """

    def __init__(self, n: int, m: int, ny: int, nu: int):
        _check_horizons(ny, nu)
        if n < 0 or m < 1:
            raise ValueError(f"orders must satisfy n >= 0 and m >= 1, got n={n}, m={m}")
        self.n, self.m, self.ny, self.nu = int(n), int(m), int(ny), int(nu)
        j = np.arange(ny)[:, None]
        # Padded coefficient vectors end with one zero; indices past the order point at it.
        self._cb_idx = np.minimum(np.arange(ny), m)                       # b_{j+1} -> bpad[j]
        self._hb_idx = np.minimum(j + np.arange(1, m)[None, :], m)        # b_{j+p+2} -> bpad[j+p+1]
        self._ha_idx = np.minimum(j + 1 + np.arange(n)[None, :], n + 1)   # A_{j+q+1} -> Apad[j+q+1]
        lag = j - np.arange(nu)[None, :]
        self._h_idx = np.where(lag >= 0, lag, ny)                          # h[j-c], 0 above diagonal
        self._rhs = np.zeros((ny, 1 + (m - 1) + n))
        self._bpad = np.zeros(m + 1)
        self._Apad = np.zeros(n + 2)
        self._hpad = np.zeros(ny + 1)
        self._one = np.ones(1)

    def stacked(self, model: CarimaModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(C_b e_1, H_b, H_A)`` of ``model``: the right-hand sides that ``C_A^{-1}`` acts on."""
        self._check_model(model)
        self._fill(model.A, model.b)
        rhs = self._rhs.copy()
        return rhs[:, 0], rhs[:, 1 : self.m], rhs[:, self.m :]

    def build(self, model: CarimaModel) -> PredictionMatrices:
        """Prediction matrices ``H, P, Q`` of ``model`` (see the module docstring)."""
        self._check_model(model)
        return self.build_from(model.A, model.b)

    def build_from(self, A: np.ndarray, b: np.ndarray) -> PredictionMatrices:
        """As :meth:`build`, from coefficient arrays already known to be valid.

        ``A`` (n + 1,) monic and ``b`` (m,) finite, as a :class:`CarimaModel` holds them; no checks
        (the controller's per-step path, where the arrays come from a validated structure).
        """
        self._fill(A, b)
        from scipy.signal import lfilter  # imported on use: scipy.signal costs ~0.4 s to import

        G = lfilter(self._one, A, self._rhs, axis=0)
        hpad = self._hpad
        hpad[: self.ny] = G[:, 0]
        return PredictionMatrices(H=hpad[self._h_idx], P=G[:, 1 : self.m], Q=G[:, self.m :])

    def _fill(self, A: np.ndarray, b: np.ndarray) -> None:
        m, n, rhs = self.m, self.n, self._rhs
        self._bpad[:m] = b
        self._Apad[: n + 1] = A
        rhs[:, 0] = self._bpad[self._cb_idx]
        if m > 1:
            rhs[:, 1:m] = self._bpad[self._hb_idx]
        if n:
            rhs[:, m:] = self._Apad[self._ha_idx]

    def _check_model(self, model: CarimaModel) -> None:
        if model.n != self.n or model.m != self.m:
            raise ShapeError(
                f"model orders (n={model.n}, m={model.m}) differ from the builder's (n={self.n}, m={self.m})"
            )


def stacked_matrices(model: CarimaModel, ny: int, nu: int):
    """The paper's stacked matrices ``(C_A, C_b, H_A, H_b)`` of eq 7, as dense arrays.

    ``C_A`` is (ny, ny), ``C_b`` (ny, nu), ``H_A`` (ny, n), ``H_b`` (ny, m - 1); see the module
    docstring. Meant for inspection and documentation; :class:`PredictionBuilder` is the fast path.
    """
    builder = PredictionBuilder(model.n, model.m, ny, nu)
    cb0, Hb, HA = builder.stacked(model)
    Apad = np.zeros(ny)
    k = min(ny, model.n + 1)
    Apad[:k] = model.A[:k]
    lag = np.arange(ny)[:, None] - np.arange(ny)[None, :]
    C_A = np.where(lag >= 0, Apad[np.clip(lag, 0, ny - 1)], 0.0)
    cbpad = np.append(cb0, 0.0)
    C_b = cbpad[builder._h_idx]
    return C_A, C_b, HA, Hb


def prediction_matrices(model: CarimaModel, ny: int, nu: int) -> PredictionMatrices:
    """Prediction matrices of ``model`` for horizons ``(ny, nu)`` (one-off convenience)."""
    return PredictionBuilder(model.n, model.m, ny, nu).build(model)


def free_response(pm: PredictionMatrices, du_past, y_past) -> np.ndarray:
    """Free response ``phi = P du_past - Q y_past`` [unit of y], shape (ny,).

    Parameters
    ----------
    pm : PredictionMatrices
    du_past : array_like, shape (m - 1,)
        ``[du_{k-1}, .., du_{k-m+1}]``, most recent first.
    y_past : array_like, shape (n,)
        ``[y_k, .., y_{k-n+1}]``, most recent first.
    """
    du_past = np.asarray(du_past, dtype=float)
    y_past = np.asarray(y_past, dtype=float)
    if du_past.shape != (pm.P.shape[1],):
        raise ShapeError(f"du_past must have shape ({pm.P.shape[1]},), got {du_past.shape}")
    if y_past.shape != (pm.Q.shape[1],):
        raise ShapeError(f"y_past must have shape ({pm.Q.shape[1]},), got {y_past.shape}")
    return pm.P @ du_past - pm.Q @ y_past
