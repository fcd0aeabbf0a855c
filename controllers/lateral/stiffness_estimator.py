"""An extended Kalman filter on the front and rear cornering stiffness, from measured motion.

The lateral bicycle model's velocity states ``w = (ydot, psidot)`` (per-tyre stiffness ``Cf``,
``Cr``, two tyres per axle, ``cf = 2 Cf``, ``cr = 2 Cr``) obey ``w' = A(theta) w + B(theta) delta``:

    A = [[-(cf + cr)/(m vx),          -vx - (cf lf - cr lr)/(m vx)],
         [-(cf lf - cr lr)/(Iz vx),   -(cf lf^2 + cr lr^2)/(Iz vx)]],     B = [cf/m, cf lf/Iz]

Between two controller samples (period ``Ts``, steering ``delta_{k-1}`` held, as the MPC applies
it) this is exactly ``w_k = Ad w_{k-1} + Bd delta_{k-1}`` with the zero-order-hold ``Ad``, ``Bd``
(in closed form, :func:`zoh_2x2`), so the filter predicts the measured ``w_k`` from ``w_{k-1}`` without
differentiating a measurement and without an integration-rule error. The state of the filter is
the stiffness relative to its nominal value, ``theta = theta_nom * x`` (a random walk: the
forgetting factor ``forgetting`` inflates its covariance by ``1/forgetting`` per update); the
measurement Jacobian is taken by central differences. The residuals are scaled to acceleration
over a sample (``(e_v, vx e_r) / (g Ts)``, variance ``noise_std^2``). Further:

* **excitation monitoring**: a sample updates the estimate only when the interval carries
  information, ``|alpha_f| + |alpha_r| >= min_slip`` [rad] at either end (the slip angles
  ``alpha_f = delta - (ydot + lf psidot)/vx``, ``alpha_r = -(ydot - lr psidot)/vx``); without it
  (straight driving) the estimate and its covariance stay as they are: no drift, no wind-up;
* **bounds**: each ratio ``x`` is kept in ``[low, high]`` (default 0.5 .. 2 x nominal);
* **trust**: :attr:`StiffnessEstimator.trusted` once ``min_updates`` excited samples have been
  taken and the relative standard deviation of both estimates is below ``trust_std``.
"""

from __future__ import annotations

import cmath
import math
from dataclasses import dataclass

import numpy as np

G = 9.81  # [m/s^2], only to scale the equations


@dataclass(frozen=True)
class EstimatorTuning:
    """Tuning of :class:`StiffnessEstimator` (see the module docstring)."""

    forgetting: float = 0.995
    initial_std: float = 0.5  # prior standard deviation of each ratio x
    noise_std: float = 0.002  # standard deviation of a scaled residual (acceleration over g)
    min_slip: float = 2e-3  # [rad] |alpha_f| + |alpha_r| below which a sample is not used
    low: float = 0.5
    high: float = 2.0
    min_updates: int = 10
    trust_std: float = 0.1

    def __post_init__(self):
        if not 0.0 < self.forgetting <= 1.0:
            raise ValueError(f"forgetting must be in (0, 1], got {self.forgetting}")
        if not 0.0 < self.low < 1.0 < self.high:
            raise ValueError(f"the bounds must satisfy 0 < low < 1 < high, got {self.low}, {self.high}")
        for name in ("initial_std", "noise_std", "trust_std"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")


class StiffnessEstimator:
    """EKF estimate of ``(Cf, Cr)`` [N/rad per tyre] from samples of ``(ydot, psidot, delta, vx)``.

    ``m`` [kg], ``Iz`` [kg m^2], ``lf``, ``lr`` [m]: the vehicle (known); ``Cf``, ``Cr``: the
    nominal stiffnesses, the prior. Call :meth:`update` at every controller sample with the
    measurements at ``t_k`` and the steering applied over ``[t_{k-1}, t_k)``.
    """

    def __init__(self, m: float, Iz: float, lf: float, lr: float, Cf: float, Cr: float, Ts: float,
                 tuning: EstimatorTuning | None = None):
        if not (m > 0 and Iz > 0 and lf > 0 and lr > 0 and Cf > 0 and Cr > 0 and Ts > 0):
            raise ValueError("m, Iz, lf, lr, Cf, Cr and Ts must be > 0")
        self.m, self.Iz, self.lf, self.lr, self.Ts = m, Iz, lf, lr, Ts
        self.nominal = np.array([Cf, Cr], dtype=float)
        self.tuning = tuning or EstimatorTuning()
        self.reset()

    def reset(self) -> None:
        t = self.tuning
        self.x = np.ones(2)  # the ratios to the nominal stiffness
        self.P = np.eye(2) * t.initial_std ** 2
        self.updates = 0
        self._last: tuple[float, float, float, float] | None = None

    @property
    def stiffness(self) -> tuple[float, float]:
        """The current estimate ``(Cf, Cr)`` [N/rad per tyre]."""
        Cf, Cr = self.nominal * self.x
        return float(Cf), float(Cr)

    @property
    def relative_std(self) -> tuple[float, float]:
        """The standard deviation of each estimate relative to it (from the RLS covariance)."""
        std = np.sqrt(np.maximum(np.diag(self.P), 0.0))
        return float(std[0] / self.x[0]), float(std[1] / self.x[1])

    @property
    def trusted(self) -> bool:
        return self.updates >= self.tuning.min_updates and max(self.relative_std) < self.tuning.trust_std

    def _slips(self, ydot: float, psidot: float, delta: float, vx: float) -> tuple[float, float]:
        return delta - (ydot + self.lf * psidot) / vx, -(ydot - self.lr * psidot) / vx

    def predicted(self, x: np.ndarray, w: np.ndarray, delta: float, vx: float) -> np.ndarray:
        """``w_k`` predicted from ``w_{k-1}`` over one sample with stiffness ratios ``x``."""
        cf, cr = 2.0 * self.nominal * x
        m, Iz, lf, lr = self.m, self.Iz, self.lf, self.lr
        a11 = -(cf + cr) / (m * vx)
        a12 = -vx - (cf * lf - cr * lr) / (m * vx)
        a21 = -(cf * lf - cr * lr) / (Iz * vx)
        a22 = -(cf * lf * lf + cr * lr * lr) / (Iz * vx)
        (d11, d12, d21, d22), (g1, g2) = zoh_2x2(a11, a12, a21, a22, cf / m, cf * lf / Iz, self.Ts)
        return np.array([d11 * w[0] + d12 * w[1] + g1 * delta, d21 * w[0] + d22 * w[1] + g2 * delta])


    def update(self, ydot: float, psidot: float, delta: float, vx: float) -> bool:
        """Take the sample at ``t_k`` (``delta``: the steering held over ``[t_{k-1}, t_k)``);
        True when it updated the estimate (the interval was excited)."""
        last, self._last = self._last, (ydot, psidot, delta, vx)
        if last is None or not vx > 0.1:
            return False
        ydot0, psidot0, _, vx0 = last
        t = self.tuning
        excited = max(sum(map(abs, self._slips(ydot0, psidot0, delta, vx0))),
                      sum(map(abs, self._slips(ydot, psidot, delta, vx))))
        if excited < t.min_slip:
            return False
        v = 0.5 * (vx0 + vx)
        w0, w1 = np.array([ydot0, psidot0]), np.array([ydot, psidot])
        scale = np.array([1.0, v]) / (G * self.Ts)  # residuals as acceleration over g
        h = self.predicted(self.x, w0, delta, v)
        H = np.empty((2, 2))
        for j in range(2):
            step = np.zeros(2)
            step[j] = 1e-4 * max(1.0, abs(self.x[j]))
            H[:, j] = (self.predicted(self.x + step, w0, delta, v) - self.predicted(self.x - step, w0, delta, v)) \
                * scale / (2 * step[j])
        P = self.P / t.forgetting
        S = H @ P @ H.T + np.eye(2) * t.noise_std ** 2
        K = P @ H.T @ np.linalg.inv(S)
        self.x = np.clip(self.x + K @ ((w1 - h) * scale), t.low, t.high)
        self.P = (np.eye(2) - K @ H) @ P
        self.P = 0.5 * (self.P + self.P.T)
        self.updates += 1
        return True


def _phi1(z: complex) -> complex:
    """``(e^z - 1) / z``, accurate near 0."""
    if abs(z) < 1e-3:  # the series: its first omitted term is below 1e-14
        return 1.0 + z / 2.0 + z * z / 6.0 + z * z * z / 24.0
    if z.imag == 0.0:
        return math.expm1(z.real) / z.real
    return (cmath.exp(z) - 1.0) / z  # |z| >= 1e-3: the cancellation costs at most 1e-13


def zoh_2x2(a11: float, a12: float, a21: float, a22: float, b1: float, b2: float, T: float):
    """The zero-order hold of ``w' = A w + b u`` over ``T``: ``(Ad, bd)`` with ``Ad = e^{AT}``
    (row by row: ``(d11, d12, d21, d22)``) and ``bd = int_0^T e^{As} ds b``, in closed form from
    the eigenvalues ``lambda = s +- delta`` of the 2x2 ``A`` (``s = tr A / 2``), so no matrix
    exponential is needed:

        e^{At} = (e^{l1 t} + e^{l2 t})/2 I + (e^{l1 t} - e^{l2 t})/(2 delta) (A - s I)

    and the same with ``int_0^T e^{l s} ds = T phi1(l T)``; a double eigenvalue (``delta`` -> 0)
    takes the limits ``t e^{st}`` and its integral."""
    s = 0.5 * (a11 + a22)
    delta = cmath.sqrt(s * s - (a11 * a22 - a12 * a21))
    l1, l2 = s + delta, s - delta
    e1, e2 = cmath.exp(l1 * T), cmath.exp(l2 * T)
    f1, f2 = T * _phi1(l1 * T), T * _phi1(l2 * T)
    if abs(delta) * T > 1e-6:
        c, k = 0.5 * (e1 + e2), (e1 - e2) / (2.0 * delta)
        ci, ki = 0.5 * (f1 + f2), (f1 - f2) / (2.0 * delta)
    else:  # a double eigenvalue s: e^{At} = e^{sT} (I + (A - sI) T)
        es = cmath.exp(s * T)
        c, k = es, T * es
        ci = T * _phi1(s * T)
        ki = T * T / 2.0 if abs(s * T) < 1e-5 else (es * (s * T - 1.0) + 1.0) / (s * s)
    m11, m22 = a11 - s, a22 - s  # A - s I
    Ad = ((c + k * m11).real, (k * a12).real, (k * a21).real, (c + k * m22).real)
    i11, i12, i21, i22 = ci + ki * m11, ki * a12, ki * a21, ci + ki * m22  # int_0^T e^{As} ds
    return Ad, ((i11 * b1 + i12 * b2).real, (i21 * b1 + i22 * b2).real)
