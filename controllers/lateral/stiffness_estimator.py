"""An extended Kalman filter on the front and rear cornering stiffness, from measured motion.

The lateral bicycle model's velocity states ``w = (ydot, psidot)`` (per-tyre stiffness ``Cf``,
``Cr``, two tyres per axle, ``cf = 2 Cf``, ``cr = 2 Cr``) obey ``w' = A(theta) w + B(theta) delta``:

    A = [[-(cf + cr)/(m vx),          -vx - (cf lf - cr lr)/(m vx)],
         [-(cf lf - cr lr)/(Iz vx),   -(cf lf^2 + cr lr^2)/(Iz vx)]],     B = [cf/m, cf lf/Iz]

Between two controller samples (period ``Ts``, steering ``delta_{k-1}`` held, as the MPC applies
it) this is exactly ``w_k = Ad w_{k-1} + Bd delta_{k-1}`` with the zero-order-hold ``Ad``, ``Bd``
(one matrix exponential), so the filter predicts the measured ``w_k`` from ``w_{k-1}`` without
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
        from scipy.linalg import expm

        cf, cr = 2.0 * self.nominal * x
        m, Iz, lf, lr = self.m, self.Iz, self.lf, self.lr
        M = np.zeros((3, 3))
        M[0, 0] = -(cf + cr) / (m * vx)
        M[0, 1] = -vx - (cf * lf - cr * lr) / (m * vx)
        M[1, 0] = -(cf * lf - cr * lr) / (Iz * vx)
        M[1, 1] = -(cf * lf * lf + cr * lr * lr) / (Iz * vx)
        M[0, 2], M[1, 2] = cf / m, cf * lf / Iz
        E = expm(M * self.Ts)
        return E[:2, :2] @ w + E[:2, 2] * delta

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
