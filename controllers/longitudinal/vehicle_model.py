"""Longitudinal point-mass vehicle (paper 1, eq 2, corrected), its linearisation and ZOH.

The model, per unit mass, is

.. math::

    \\dot v = f(v, u; \\theta, s) = u - k_d\\, v |v|
              - C_r \\beta(s) g \\cos\\theta \\tanh(v / v_\\varepsilon) - g \\sin\\theta,
    \\qquad k_d = \\frac{C_d \\rho A_f}{2 m},
    \\qquad \\beta(s) = 1 + k_\\beta \\min(|s|, 1),

with speed ``v`` [m/s], commanded acceleration ``u`` [m/s^2], road grade ``theta`` [rad] and slip
ratio ``s`` [1]. Two corrections to the printed eq 2 (see ``docs/longitudinal-mpc.md``): the drag
uses ``v|v|`` instead of ``v^2`` and the rolling resistance is multiplied by a smooth sign
``tanh(v / v_eps)``, so a car at rest with ``u = 0`` on a flat road stays at rest instead of being
pushed backwards by its rolling resistance. The plant FMU implements the same equation.

Linearisation around an operating point ``(v0, u0)`` at fixed ``(theta, s)`` gives the affine
model ``dv/dt ~= a v + b u + d`` and the zero-order hold turns it into
``v[k+1] = ad v[k] + bd u[k] + dd``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from controllers.base import check_ranges
from controllers.ranges import ranged

__all__ = [
    "AffineModel",
    "DiscreteAffineModel",
    "VehicleParameters",
    "acceleration",
    "beta",
    "discretise_zoh",
    "linearise",
    "speed_derivative",
    "zoh_scalar",
]


@dataclass(frozen=True)
class VehicleParameters:
    """Physical parameters of the point-mass model (SI units).

    Attributes
    ----------
    m : float
        Vehicle mass [kg].
    Cd : float
        Aerodynamic drag coefficient [1].
    rho : float
        Air density [kg/m^3].
    Af : float
        Frontal area [m^2].
    Cr : float
        Rolling-resistance coefficient [1].
    g : float
        Gravitational acceleration [m/s^2].
    k_beta : float
        Slope of the slip influence factor ``beta(s) = 1 + k_beta min(|s|, 1)`` [1].
    v_eps : float
        Speed scale of the smooth sign ``tanh(v / v_eps)`` of the rolling resistance [m/s].
    """

    m: float = ranged(1500.0, "> 0")
    Cd: float = ranged(0.30, ">= 0")
    rho: float = ranged(1.2, "> 0")
    Af: float = ranged(2.2, "> 0")
    Cr: float = ranged(0.015, ">= 0")
    g: float = ranged(9.81, "> 0")
    k_beta: float = ranged(2.0, ">= 0")
    v_eps: float = ranged(0.1, "> 0")
    k_drag: float = field(init=False, repr=False)
    """Drag factor per unit mass ``k_d = Cd rho Af / (2 m)`` [1/m] (derived)."""

    def __post_init__(self):
        check_ranges(self)
        object.__setattr__(self, "k_drag", 0.5 * self.Cd * self.rho * self.Af / self.m)


@dataclass(frozen=True)
class AffineModel:
    """Continuous affine model ``dv/dt = a v + b u + d`` valid near ``(v0, u0)``.

    Attributes
    ----------
    a : float
        ``df/dv`` at the operating point [1/s].
    b : float
        ``df/du`` [1] (equal to 1 for eq 2, kept for generality).
    d : float
        Affine term ``f(v0, u0) - a v0 - b u0`` [m/s^2].
    v0, u0 : float
        The operating point [m/s], [m/s^2].
    """

    a: float
    b: float
    d: float
    v0: float
    u0: float


@dataclass(frozen=True)
class DiscreteAffineModel:
    """Discrete affine model ``v[k+1] = ad v[k] + bd u[k] + dd`` at sample period ``Ts`` [s]."""

    ad: float
    bd: float
    dd: float
    Ts: float


def beta(s: float, k_beta: float) -> float:
    """Slip influence factor ``beta(s) = 1 + k_beta min(|s|, 1)`` [1]."""
    return 1.0 + k_beta * min(abs(s), 1.0)


def acceleration(v: float, u: float, theta: float, s: float, p: VehicleParameters) -> float:
    """Right-hand side of the corrected eq 2: ``dv/dt`` [m/s^2].

    Parameters
    ----------
    v : float
        Speed [m/s].
    u : float
        Commanded acceleration [m/s^2].
    theta : float
        Road grade [rad], positive uphill.
    s : float
        Slip ratio [1].
    p : VehicleParameters
        Vehicle parameters.
    """
    rolling = p.Cr * beta(s, p.k_beta) * p.g * math.cos(theta) * math.tanh(v / p.v_eps)
    return u - p.k_drag * v * abs(v) - rolling - p.g * math.sin(theta)


def speed_derivative(v0: float, theta: float, s: float, p: VehicleParameters) -> float:
    """``a = df/dv`` at speed ``v0`` [1/s] (see :func:`linearise`); independent of ``u``."""
    sech2 = 1.0 - math.tanh(v0 / p.v_eps) ** 2
    return -2.0 * p.k_drag * abs(v0) - p.Cr * beta(s, p.k_beta) * p.g * math.cos(theta) * sech2 / p.v_eps


def linearise(v0: float, u0: float, theta: float, s: float, p: VehicleParameters) -> AffineModel:
    """First-order Taylor expansion of eq 2 around ``(v0, u0)`` at fixed ``(theta, s)``.

    .. math::

        a = -2 k_d |v_0| - \\frac{C_r \\beta(s) g \\cos\\theta}{v_\\varepsilon}
            \\left(1 - \\tanh^2(v_0 / v_\\varepsilon)\\right),
        \\quad b = 1, \\quad d = f(v_0, u_0) - a v_0 - b u_0

    Parameters
    ----------
    v0 : float
        Operating speed [m/s].
    u0 : float
        Operating input [m/s^2]; it only enters the affine term ``d``.
    theta : float
        Road grade [rad].
    s : float
        Slip ratio [1].
    p : VehicleParameters
        Vehicle parameters.

    Returns
    -------
    AffineModel
    """
    a = speed_derivative(v0, theta, s, p)
    b = 1.0
    d = acceleration(v0, u0, theta, s, p) - a * v0 - b * u0
    return AffineModel(a=a, b=b, d=d, v0=v0, u0=u0)


def discretise_zoh(model: AffineModel, Ts: float) -> DiscreteAffineModel:
    """Zero-order-hold discretisation with :func:`scipy.signal.cont2discrete`.

    The affine term is treated as a second, constant input held over the sample, so ``dd`` is
    exact for a constant ``d``:

    .. math::

        a_d = e^{a T_s}, \\quad [b_d, d_d] = \\int_0^{T_s} e^{a \\tau} d\\tau \\, [b, d]

    Parameters
    ----------
    model : AffineModel
        Continuous affine model.
    Ts : float
        Sample period [s], > 0.
    """
    if not Ts > 0:
        raise ValueError(f"sample period Ts must be > 0, got {Ts}")
    A = np.array([[model.a]])
    B = np.array([[model.b, model.d]])
    C = np.array([[1.0]])
    D = np.zeros((1, 2))
    from scipy.signal import cont2discrete  # imported on use: ~0.4 s to import

    Ad, Bd, _, _, _ = cont2discrete((A, B, C, D), Ts, method="zoh")
    return DiscreteAffineModel(ad=float(Ad[0, 0]), bd=float(Bd[0, 0]), dd=float(Bd[0, 1]), Ts=Ts)


def zoh_scalar(model: AffineModel, Ts: float) -> DiscreteAffineModel:
    """Closed-form ZOH of the scalar affine model; equal to :func:`discretise_zoh`, much faster.

    ``ad = exp(a Ts)`` and ``[bd, dd] = g [b, d]`` with ``g = (exp(a Ts) - 1) / a``
    (``g = Ts`` in the limit ``a -> 0``; ``expm1`` keeps it accurate for small ``|a Ts|``).
    Used in the controller's per-step path, where ``cont2discrete`` (a matrix exponential of an
    augmented matrix) costs tens of microseconds.
    """
    if not Ts > 0:
        raise ValueError(f"sample period Ts must be > 0, got {Ts}")
    aT = model.a * Ts
    gain = Ts if abs(aT) < 1e-12 else math.expm1(aT) / model.a
    return DiscreteAffineModel(ad=math.exp(aT), bd=gain * model.b, dd=gain * model.d, Ts=Ts)
