"""Lateral bicycle model (paper 2, eqs 1-11, corrected), named parameter sets and its ZOH.

Continuous model (``shared/notes/controllers.md``, "Lateral bicycle model"), states
``[y, ydot, psi, psidot]``, input the road-wheel angle ``delta`` [rad], longitudinal speed
``vx > 0`` [m/s], per-tyre cornering stiffnesses ``Cf``, ``Cr`` (the axle has ``2 Cf``, ``2 Cr``)::

    A = [[0, 1, 0, 0],
         [0, -2(Cf+Cr)/(m vx), 0, -vx - 2(Cf lf - Cr lr)/(m vx)],
         [0, 0, 0, 1],
         [0, -2(Cf lf - Cr lr)/(Iz vx), 0, -2(Cf lf^2 + Cr lr^2)/(Iz vx)]]
    B = [0, 2 Cf/m, 0, 2 Cf lf/Iz]^T

This is exactly the plant of the ``BicycleLateral`` FMU. ``y`` is the integral of the body-frame
lateral velocity ``ydot``, not the lateral position on the road: the global position obeys
``Y' = vx sin(psi) + ydot cos(psi)``, so during a lane change most of the lateral motion comes from
the heading (``vx psi``), which ``y`` does not see. The controller therefore uses the *road-frame*
form :func:`road_frame_matrices`: the same rows for ``ydot``, ``psi``, ``psidot`` and, in place of
``y``, the lateral position ``Y`` of a straight road along ``X``, linearised for small ``psi``::

    Y' = ydot + vx psi            (first row [0, 1, vx, 0])

Since no other state depends on ``y``, replacing it loses nothing.

Discretisation is the exact zero-order hold (``scipy.signal.cont2discrete``, method ``zoh``).
Forward Euler (:func:`discretise` with ``method="euler"``) is kept only to show that it is
unstable at 1 and 3 m/s with these parameters (``|1 + lambda Ts| > 1`` for the fast lateral modes,
about -113 and -35 1/s for the small car). :class:`DiscreteModelCache` re-discretises when ``vx``
changes and keeps the results keyed by ``vx`` rounded to a resolution.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass
from typing import Literal

import numpy as np

from controllers.base import ParameterError, check_ranges
from controllers.ranges import REQUIRED, ranged

__all__ = [
    "PARAMETER_SETS",
    "BicycleParameters",
    "DiscreteModel",
    "DiscreteModelCache",
    "continuous_matrices",
    "discretise",
    "parameter_set",
    "road_frame_matrices",
]


@dataclass(frozen=True)
class BicycleParameters:
    """Physical parameters of the lateral bicycle model (SI units).

    Attributes
    ----------
    m : float
        Vehicle mass [kg].
    Iz : float
        Yaw moment of inertia [kg m^2] (paper 2's "l_z").
    lf, lr : float
        Distances from the centre of gravity to the front and rear axle [m].
    Cf, Cr : float
        Cornering stiffness of ONE front / rear tyre [N/rad]; the axle stiffness is ``2 Cf``,
        ``2 Cr`` (the factor 2 of eqs 3-11). These are the values of the FMU parameters ``Cf``, ``Cr``.
    length, width : float
        Body length and width [m], for the clearance to obstacles and the lane boundaries (the
        body rectangle is centred on the centre of gravity).
    """

    m: float = ranged(REQUIRED, "> 0")
    Iz: float = ranged(REQUIRED, "> 0")
    lf: float = ranged(REQUIRED, "> 0")
    lr: float = ranged(REQUIRED, "> 0")
    Cf: float = ranged(REQUIRED, "> 0")
    Cr: float = ranged(REQUIRED, "> 0")
    length: float = ranged(REQUIRED, "> 0")
    width: float = ranged(REQUIRED, "> 0")

    def __post_init__(self):
        check_ranges(self)

    @property
    def wheelbase(self) -> float:
        return self.lf + self.lr

    @property
    def understeer_gradient(self) -> float:
        """``K_us = (m / L)(lr / (2 Cf) - lf / (2 Cr))`` [rad s^2/m] (> 0: understeer)."""
        return self.m / self.wheelbase * (self.lr / (2 * self.Cf) - self.lf / (2 * self.Cr))


#: Named parameter sets. ``passenger_car``: MathWorks Lane Keeping Assist example (5 x 2 m body
#: as in MathWorks' obstacle-avoidance example). ``small_car``: F1TENTH-like 1:10 model car with
#: axle cornering stiffnesses 94 and 101 N/rad, i.e. per tyre 47 and 50.5 N/rad (0.55 x 0.30 m body).
PARAMETER_SETS: dict[str, BicycleParameters] = {
    "passenger_car": BicycleParameters(m=1575.0, Iz=2875.0, lf=1.2, lr=1.6, Cf=19000.0, Cr=33000.0,
                                       length=5.0, width=2.0),
    "small_car": BicycleParameters(m=3.74, Iz=0.04712, lf=0.15875, lr=0.17145, Cf=47.0, Cr=50.5,
                                   length=0.55, width=0.30),
}


def parameter_set(name: str) -> BicycleParameters:
    """The named parameter set; ParameterError listing the names when unknown."""
    try:
        return PARAMETER_SETS[name]
    except KeyError:
        raise ParameterError(f"unknown parameter set '{name}'; known: {', '.join(PARAMETER_SETS)}") from None


def _check_speed(vx: float) -> None:
    if not (math.isfinite(vx) and vx > 0):
        raise ValueError(f"vx must be a finite speed > 0 (the model has 1/vx terms), got {vx}")


def continuous_matrices(p: BicycleParameters, vx: float) -> tuple[np.ndarray, np.ndarray]:
    """``(A, B)`` of the corrected bicycle model, states ``[y, ydot, psi, psidot]``; ``B`` is (4, 1)."""
    _check_speed(vx)
    cf, cr = 2.0 * p.Cf, 2.0 * p.Cr  # axle stiffnesses
    A = np.array([
        [0.0, 1.0, 0.0, 0.0],
        [0.0, -(cf + cr) / (p.m * vx), 0.0, -vx - (cf * p.lf - cr * p.lr) / (p.m * vx)],
        [0.0, 0.0, 0.0, 1.0],
        [0.0, -(cf * p.lf - cr * p.lr) / (p.Iz * vx), 0.0, -(cf * p.lf**2 + cr * p.lr**2) / (p.Iz * vx)],
    ])
    B = np.array([[0.0], [cf / p.m], [0.0], [cf * p.lf / p.Iz]])
    return A, B


def road_frame_matrices(p: BicycleParameters, vx: float) -> tuple[np.ndarray, np.ndarray]:
    """``(A, B)`` with states ``[Y, ydot, psi, psidot]``: ``y`` replaced by ``Y' = ydot + vx psi``."""
    A, B = continuous_matrices(p, vx)
    A[0, 2] = vx
    return A, B


@dataclass(frozen=True, eq=False)
class DiscreteModel:
    """``x[k+1] = Ad x[k] + Bd delta[k]`` at speed ``vx`` [m/s] and sample period ``Ts`` [s]."""

    Ad: np.ndarray
    Bd: np.ndarray
    vx: float
    Ts: float


def discretise(A: np.ndarray, B: np.ndarray, Ts: float,
               method: Literal["zoh", "euler"] = "zoh") -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order hold (``cont2discrete``) or forward Euler ``(I + A Ts, B Ts)``."""
    if not Ts > 0:
        raise ValueError(f"Ts must be > 0, got {Ts}")
    if method == "zoh":
        n = A.shape[0]
        from scipy.signal import cont2discrete  # imported on use: ~0.4 s to import

        Ad, Bd, *_ = cont2discrete((A, B, np.eye(n), np.zeros((n, B.shape[1]))), Ts, method="zoh")
        return Ad, Bd
    if method == "euler":
        return np.eye(A.shape[0]) + Ts * A, Ts * B
    raise ValueError(f"method must be 'zoh' or 'euler', got {method!r}")


class DiscreteModelCache:
    """Road-frame ZOH models by speed: re-discretised when ``vx`` changes, kept by rounded ``vx``.

    ``vx`` is rounded to the nearest multiple of ``resolution`` [m/s] (0 = exact value) and raised
    to at least ``vx_min`` (the model is singular at rest) before linearising. At most
    ``max_entries`` models are kept (least recently used dropped first).
    """

    def __init__(self, params: BicycleParameters, Ts: float, resolution: float = 0.0,
                 vx_min: float = 0.1, max_entries: int = 64):
        if resolution < 0 or not vx_min > 0 or max_entries < 1:
            raise ValueError("resolution must be >= 0, vx_min > 0 and max_entries >= 1")
        self.params, self.Ts = params, Ts
        self.resolution, self.vx_min, self.max_entries = resolution, vx_min, max_entries
        self._models: OrderedDict[float, DiscreteModel] = OrderedDict()
        self.misses = 0

    def operating_speed(self, vx: float) -> float:
        """The speed the model for ``vx`` is linearised at."""
        if not math.isfinite(vx):
            raise ValueError(f"vx must be finite, got {vx}")
        if self.resolution > 0:
            vx = round(vx / self.resolution) * self.resolution
        return max(vx, self.vx_min)

    def __call__(self, vx: float) -> DiscreteModel:
        key = self.operating_speed(vx)
        model = self._models.get(key)
        if model is not None:
            self._models.move_to_end(key)
            return model
        self.misses += 1
        Ad, Bd = discretise(*road_frame_matrices(self.params, key), self.Ts)
        Ad.flags.writeable = False
        Bd.flags.writeable = False
        model = DiscreteModel(Ad, Bd, key, self.Ts)
        self._models[key] = model
        if len(self._models) > self.max_entries:
            self._models.popitem(last=False)
        return model
