"""The CARIMA prediction model of the longitudinal MPC, built from the linearised eq 2.

Default structure (no actuator lag, no input delay): the ZOH of ``dv/dt = a v + b u + d`` is
``v[k+1] = ad v[k] + bd u[k] + dd``, i.e.

.. math::

    a(z) = 1 - a_d z^{-1}, \\quad b(z) = b_d z^{-1}, \\quad
    A(z) = a(z)(1 - z^{-1}) = 1 - (1 + a_d) z^{-1} + a_d z^{-2},

so ``n = 2`` and ``m = 1`` (no past input increments enter the free response). The affine term
``dd`` is absorbed by the integrator (see :mod:`controllers.longitudinal.carima`).

Two optional structure extensions raise the orders (both default to off, matching the plant FMU):

- ``input_delay_steps = k_d``: ``b(z)`` is multiplied by ``z^{-k_d}`` (``m = 1 + k_d``);
- ``actuator_time_constant = tau > 0``: a first-order lag ``tau da/dt = u - a`` between the command
  and the acceleration acting on the car; the two-state model is discretised with
  :func:`scipy.signal.cont2discrete` and turned into a transfer function (``n = 3``, ``m = 2 + k_d``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from controllers.base import ParameterError, check_ranges
from controllers.longitudinal.carima import CarimaModel, PredictionBuilder, PredictionMatrices
from controllers.longitudinal.vehicle_model import (
    AffineModel,
    VehicleParameters,
    linearise,
    speed_derivative,
    zoh_scalar,
)
from controllers.ranges import ranged

__all__ = ["ModelStructure", "VehiclePredictor", "vehicle_carima"]


@dataclass(frozen=True)
class ModelStructure:
    """Structure options of the prediction model.

    Attributes
    ----------
    input_delay_steps : int
        Pure input delay [samples], >= 0.
    actuator_time_constant : float
        Time constant of a first-order actuator lag [s]; 0 means no lag.
    """

    input_delay_steps: int = ranged(0, "[0, 1000]", why="the prediction matrices grow with the delay")
    actuator_time_constant: float = ranged(0.0, ">= 0")

    def __post_init__(self):
        check_ranges(self)

    @property
    def orders(self) -> tuple[int, int]:
        """``(n, m)``: orders of ``A(z)`` (with integrator) and ``b(z)``."""
        na = 2 if self.actuator_time_constant > 0 else 1
        return na + 1, na + self.input_delay_steps


def _lagged_transfer_function(lin: AffineModel, Ts: float, tau: float) -> tuple[np.ndarray, np.ndarray]:
    # States [v, a_act]: dv/dt = a v + b a_act (+ d, absorbed), da_act/dt = (u - a_act) / tau.
    A = np.array([[lin.a, lin.b], [0.0, -1.0 / tau]])
    B = np.array([[0.0], [1.0 / tau]])
    C = np.array([[1.0, 0.0]])
    from scipy.signal import cont2discrete, ss2tf  # imported on use: ~0.4 s to import

    Ad, Bd, Cd, Dd, _ = cont2discrete((A, B, C, np.zeros((1, 1))), Ts, method="zoh")
    num, den = ss2tf(Ad, Bd, Cd, Dd)
    return den, num[0, 1:]  # num[0, 0] == 0: strictly proper


def vehicle_carima(lin: AffineModel, Ts: float, structure: ModelStructure = ModelStructure()) -> CarimaModel:
    """CARIMA model of the linearised vehicle for sample period ``Ts`` [s].

    Parameters
    ----------
    lin : AffineModel
        Linearisation of eq 2 at the operating point.
    Ts : float
        Sample period [s].
    structure : ModelStructure
        Optional actuator lag and input delay.

    Returns
    -------
    CarimaModel
        With orders ``structure.orders``.
    """
    if structure.actuator_time_constant > 0:
        a, b = _lagged_transfer_function(lin, Ts, structure.actuator_time_constant)
    else:
        dm = zoh_scalar(lin, Ts)
        a, b = np.array([1.0, -dm.ad]), np.array([dm.bd])
    if structure.input_delay_steps:
        b = np.concatenate([np.zeros(structure.input_delay_steps), b])
    return CarimaModel.from_transfer_function(a, b)


class VehiclePredictor:
    r"""Operating point and past data -> ``(H, phi)``, for fixed structure and horizons.

    General path: ``PredictionBuilder(...).build(vehicle_carima(linearise(...), Ts, structure))``
    and ``phi = P du_past - Q y_past``. The default structure (no actuator lag, no input delay)
    takes a closed form instead, because its CARIMA model ``(1 - a_d z^-1)(1 - z^-1) y = b_d z^-1 du``
    propagates increments geometrically: with ``c_j = sum_{i=0..j} a_d^i``,

    .. math::

        H_{j,l} = b_d \, c_{j-l} \;(j \ge l), \qquad
        \varphi_j = y_k + (y_k - y_{k-1})(c_{j+1} - 1), \qquad j = 0..n_y-1,

    which is a handful of vector operations (the controller's per-step budget is tens of
    microseconds). Both paths give the same matrices (tested).

    Parameters
    ----------
    vehicle : VehicleParameters
    Ts : float
        Sample period [s].
    structure : ModelStructure
    ny, nu : int
        Horizons.
    """

    def __init__(self, vehicle: VehicleParameters, Ts: float, structure: ModelStructure, ny: int, nu: int):
        if not Ts > 0:
            raise ParameterError(f"sample period must be > 0, got {Ts}")
        self.vehicle, self.Ts, self.structure = vehicle, Ts, structure
        self.n, self.m = structure.orders
        self.builder = PredictionBuilder(self.n, self.m, ny, nu)
        self.ny, self.nu = ny, nu
        self.closed_form = structure.actuator_time_constant == 0 and structure.input_delay_steps == 0
        self._powers = np.arange(ny + 1, dtype=float)
        self._hpad = np.zeros(ny + 1)
        lag = np.arange(ny)[:, None] - np.arange(nu)[None, :]
        self._h_idx = np.where(lag >= 0, lag, ny)

    def model(self, v: float, u: float, theta: float, s: float) -> CarimaModel:
        """The CARIMA model linearised at speed ``v`` [m/s], input ``u`` [m/s^2] (it only enters
        the absorbed affine term), grade ``theta`` [rad] and slip ``s`` [1]."""
        return vehicle_carima(linearise(v, u, theta, s, self.vehicle), self.Ts, self.structure)

    def matrices(self, v: float, u: float, theta: float, s: float) -> PredictionMatrices:
        """``H, P, Q`` of :meth:`model` (always the general path)."""
        return self.builder.build(self.model(v, u, theta, s))

    def predict(self, v: float, u: float, theta: float, s: float, y_past: np.ndarray,
                du_past: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(H, phi)`` at the operating point, with ``y_past`` (n,) and ``du_past`` (m - 1,)."""
        if not self.closed_form:
            pm = self.matrices(v, u, theta, s)
            return pm.H, pm.P @ du_past - pm.Q @ y_past
        a = speed_derivative(v, theta, s, self.vehicle)
        aT = a * self.Ts
        ad = math.exp(aT)
        bd = self.Ts if abs(aT) < 1e-12 else math.expm1(aT) / a
        c = np.cumsum(np.power(ad, self._powers))
        np.multiply(c[:-1], bd, out=self._hpad[: self.ny])
        y0 = float(y_past[0])
        phi = (c[1:] - 1.0) * (y0 - float(y_past[1])) + y0
        return self._hpad[self._h_idx], phi
