"""An extended Kalman filter on the front and rear cornering stiffness, from measured motion.

The lateral bicycle model's velocity states ``w = (ydot, psidot)`` (per-tyre stiffness ``Cf``,
``Cr``, two tyres per axle, ``cf = 2 Cf``, ``cr = 2 Cr``) obey ``w' = A(theta) w + B(theta) delta``:

    A = [[-(cf + cr)/(m vx),          -vx - (cf lf - cr lr)/(m vx)],
         [-(cf lf - cr lr)/(Iz vx),   -(cf lf^2 + cr lr^2)/(Iz vx)]],     B = [cf/m, cf lf/Iz]

Between two controller samples (period ``Ts``) the steering the controller applied at
``t_{k-1}``, ``delta_{k-1}``, reaches the wheels after an effective actuator delay ``tau``
(``0 <= tau <= delay_max``); before that the previous one, ``delta_{k-2}``, still acts. So,
exactly, with the zero-order holds ``(E(h), g(h))`` over ``h`` (in closed form, :func:`zoh_2x2`):

    w_k = E(Ts - tau) (E(tau) w_{k-1} + g(tau) delta_{k-2}) + g(Ts - tau) delta_{k-1}

and the filter predicts the measured ``w_k`` from ``w_{k-1}`` without differentiating a
measurement and without an integration-rule error. ``tau`` stands for whatever makes the wheels
lag the command (a rate-limited stepper, a servo's bandwidth): left out, that lag biases the
stiffness (by about -10 to -15 % behind the stepper actuator of the example run files, measured),
because a slower response to the command looks like a softer tyre. ``delay_max = 0`` leaves it out.

The state of the filter is ``x = (Cf / Cf_nom, Cr / Cr_nom, tau / Ts)`` (a random walk: the
forgetting factor ``forgetting`` inflates its covariance by ``1/forgetting`` per update, each
direction at most to its prior variance); the
measurement Jacobian is taken by forward differences (in the stiffness, reused while the
estimate and the speed move by less than 1 %) and in closed form in ``tau``. The residuals are scaled to acceleration
over a sample (``(e_v, vx e_r) / (g Ts)``, variance ``noise_std^2``). Further:

* **excitation monitoring**: a sample updates the estimate only when the interval carries
  information, ``|alpha_f| + |alpha_r| >= min_slip`` [rad] at either end of the interval, with the
  steering commanded at ``t_{k-1}`` (the slip angles ``alpha_f = delta - (ydot + lf psidot)/vx``,
  ``alpha_r = -(ydot - lr psidot)/vx``); without it
  (straight driving) the estimate and its covariance stay as they are: no drift, no wind-up;
  nor when a slip angle exceeds ``max_slip`` [rad] (at either end, with either command; at the
  start also with the one before, which acts there during the delay): beyond
  it a real tyre is no longer linear, its force saturates, and a sample there would read as a
  softer tyre (measured on the Pacejka twin at 20 m/s: the estimate fell to the lower bound and
  the car spun);
* **bounds**: each stiffness ratio is kept in ``[low, high]`` (default 0.5 .. 2 x nominal), the
  delay in ``[0, delay_max]``;
* **trust**: :attr:`StiffnessEstimator.trusted` once ``min_updates`` excited samples have been
  taken and the relative standard deviation of both stiffness estimates is below ``trust_std``.
"""

from __future__ import annotations

import cmath
import math
from dataclasses import dataclass

import numpy as np

from controllers.base import ParameterError, check_ranges
from controllers.ranges import INT32_MAX, ranged

G = 9.81  # [m/s^2], only to scale the equations


@dataclass(frozen=True)
class EstimatorTuning:
    """Tuning of :class:`StiffnessEstimator` (see the module docstring)."""

    forgetting: float = ranged(0.995, "(0, 1]")
    initial_std: float = ranged(0.5, "> 0")  # prior standard deviation of each stiffness ratio
    noise_std: float = ranged(0.002, "> 0")  # standard deviation of a scaled residual (acceleration over g)
    min_slip: float = ranged(2e-3, ">= 0")  # [rad] |alpha_f| + |alpha_r| below which a sample is not used
    max_slip: float = ranged(0.08, "> 0")  # [rad] a slip angle above which a sample is not used (tyre not linear)
    low: float = ranged(0.5, "(0, 1)")
    high: float = ranged(2.0, "> 1")
    min_updates: int = ranged(5, f"[0, {INT32_MAX}]")
    trust_std: float = ranged(0.1, "> 0")
    delay_max: float = ranged(0.05, ">= 0")  # [s] the largest effective actuator delay; 0: none estimated
    delay_initial_std: float = ranged(0.02, "> 0")  # [s] prior standard deviation of the delay (prior mean 0)

    def __post_init__(self):
        check_ranges(self)
        if not self.max_slip > self.min_slip:
            raise ParameterError(f"need 0 <= min_slip < max_slip, got {self.min_slip}, {self.max_slip}",
                                 ("min_slip", "max_slip"))


class StiffnessEstimator:
    """EKF estimate of ``(Cf, Cr)`` [N/rad per tyre] and the actuator delay [s] from samples of
    ``(ydot, psidot, delta, vx)``.

    ``m`` [kg], ``Iz`` [kg m^2], ``lf``, ``lr`` [m]: the vehicle (known); ``Cf``, ``Cr``: the
    nominal stiffnesses, the prior. Call :meth:`update` at every controller sample with the
    measurements at ``t_k`` and the steering commanded at ``t_{k-1}``.
    """

    def __init__(self, m: float, Iz: float, lf: float, lr: float, Cf: float, Cr: float, Ts: float,
                 tuning: EstimatorTuning | None = None):
        if not (m > 0 and Iz > 0 and lf > 0 and lr > 0 and Cf > 0 and Cr > 0 and Ts > 0):
            raise ValueError("m, Iz, lf, lr, Cf, Cr and Ts must be > 0")
        self.m, self.Iz, self.lf, self.lr, self.Ts = m, Iz, lf, lr, Ts
        self.nominal = (float(Cf), float(Cr))
        self.tuning = tuning or EstimatorTuning()
        if self.tuning.delay_max >= Ts:
            raise ValueError(f"delay_max ({self.tuning.delay_max} s) must be below the sample period ({Ts} s)")
        self._n = 3 if self.tuning.delay_max > 0 else 2
        self.reset()

    def reset(self) -> None:
        t = self.tuning
        self._x = [1.0, 1.0, 0.0][: self._n]
        variances = [t.initial_std ** 2, t.initial_std ** 2, (t.delay_initial_std / self.Ts) ** 2]
        self._prior = variances[: self._n]
        self._P = [[variances[i] if i == j else 0.0 for j in range(self._n)] for i in range(self._n)]
        self.updates = 0
        self._last: tuple[float, float, float, float] | None = None
        self._derivatives = None  # (the point, [dM/dx_f, dM/dx_r]): see _stiffness_derivatives

    @property
    def x(self) -> np.ndarray:
        """The filter's state: the stiffness ratios to the nominal values (and ``tau / Ts``)."""
        return np.array(self._x)

    @property
    def P(self) -> np.ndarray:
        """The filter's covariance of :attr:`x`."""
        return np.array(self._P)

    @property
    def ratios(self) -> tuple[float, float]:
        """The stiffness estimates relative to the nominal ``(Cf, Cr)``."""
        return self._x[0], self._x[1]

    @property
    def stiffness(self) -> tuple[float, float]:
        """The current estimate ``(Cf, Cr)`` [N/rad per tyre]."""
        return float(self.nominal[0] * self._x[0]), float(self.nominal[1] * self._x[1])

    @property
    def delay(self) -> float:
        """The current estimate of the effective actuator delay [s] (0 when not estimated)."""
        return self._x[2] * self.Ts if self._n == 3 else 0.0

    @property
    def relative_std(self) -> tuple[float, float]:
        """The standard deviation of each stiffness estimate relative to it (from the covariance)."""
        return (math.sqrt(max(self._P[0][0], 0.0)) / self._x[0], math.sqrt(max(self._P[1][1], 0.0)) / self._x[1])

    @property
    def trusted(self) -> bool:
        return self.updates >= self.tuning.min_updates and max(self.relative_std) < self.tuning.trust_std

    def _slips(self, ydot: float, psidot: float, delta: float, vx: float) -> tuple[float, float]:
        return delta - (ydot + self.lf * psidot) / vx, -(ydot - self.lr * psidot) / vx

    def _matrices(self, xf: float, xr: float, vx: float):
        cf, cr = 2.0 * self.nominal[0] * xf, 2.0 * self.nominal[1] * xr
        m, Iz, lf, lr = self.m, self.Iz, self.lf, self.lr
        return (-(cf + cr) / (m * vx), -vx - (cf * lf - cr * lr) / (m * vx),
                -(cf * lf - cr * lr) / (Iz * vx), -(cf * lf * lf + cr * lr * lr) / (Iz * vx), cf / m, cf * lf / Iz)

    def _inflated(self) -> list[list[float]]:
        """``P / forgetting``, each direction capped at its prior variance: a direction a run of
        samples does not excite (the delay under constant steering) would otherwise grow without
        bound and give the next sample that excites it an arbitrary gain. The cap scales row and
        column ``i`` by the same factor (``D P D``), so ``P`` stays positive semi-definite."""
        n, prior = self._n, self._prior
        P = [[p / self.tuning.forgetting for p in row] for row in self._P]
        d = [min(1.0, math.sqrt(prior[i] / P[i][i])) if P[i][i] > prior[i] else 1.0 for i in range(n)]
        if d == [1.0] * n:
            return P
        return [[P[i][j] * d[i] * d[j] for j in range(n)] for i in range(n)]

    def transition(self, x, vx: float):
        """The one-sample map ``w_k = M (ydot, psidot, delta0, delta1)_{k-1}`` with the parameters
        ``x``: ``M = [E(Ts - tau) E(tau) | E(Ts - tau) g(tau) | g(Ts - tau)]`` (2 x 4, row by row), and
        ``E(Ts - tau) B`` (whose product with ``delta0 - delta1`` is ``dw_k / dtau``: ``E(Ts - tau)
        E(tau)`` does not depend on ``tau``)."""
        a11, a12, a21, a22, b1, b2 = self._matrices(x[0], x[1], vx)
        tau = x[2] * self.Ts if len(x) > 2 else 0.0
        (d11, d12, d21, d22), (g1, g2) = zoh_2x2(a11, a12, a21, a22, b1, b2, self.Ts - tau)
        EB = (d11 * b1 + d12 * b2, d21 * b1 + d22 * b2)
        if tau <= 0.0:
            return (d11, d12, 0.0, g1, d21, d22, 0.0, g2), EB
        (e11, e12, e21, e22), (h1, h2) = zoh_2x2(a11, a12, a21, a22, b1, b2, tau)
        return (d11 * e11 + d12 * e21, d11 * e12 + d12 * e22, d11 * h1 + d12 * h2, g1,
                d21 * e11 + d22 * e21, d21 * e12 + d22 * e22, d21 * h1 + d22 * h2, g2), EB

    def predicted(self, x, w: tuple[float, float], delta0: float, delta1: float, vx: float) -> tuple[float, float]:
        """``w_k`` predicted from ``w_{k-1}`` over one sample with the parameters ``x`` (the
        steering ``delta0`` for the delay, then ``delta1``)."""
        M, _ = self.transition(x, vx)
        return _apply(M, (w[0], w[1], delta0, delta1))

    def _stiffness_derivatives(self, x, vx: float):
        """``dM / dx_f`` and ``dM / dx_r`` by forward differences, reused while ``x`` and ``vx`` stay
        within 1 % of the point they were taken at (the Jacobian of an EKF need not be exact: the
        residual always comes from the exact map)."""
        c = self._derivatives
        if c is not None and all(abs(a - b) <= 0.01 * max(abs(b), 0.1) for a, b in zip((*x, vx), c[0])):
            return c[1]
        M, _ = self.transition(x, vx)
        result = []
        for j in range(2):
            step = 1e-5 * max(1.0, abs(x[j]))
            xs = list(x)
            xs[j] += step
            Ms, _ = self.transition(xs, vx)
            result.append(tuple((a - b) / step for a, b in zip(Ms, M)))
        self._derivatives = ((*x, vx), result)
        return result

    def update(self, ydot: float, psidot: float, delta: float, vx: float) -> bool:
        """Take the sample at ``t_k`` (``delta``: the steering commanded at ``t_{k-1}``);
        True when it updated the estimate (the interval was excited)."""
        last, self._last = self._last, (ydot, psidot, delta, vx)
        if last is None or not vx > 0.1:
            return False
        ydot0, psidot0, delta0, vx0 = last
        t = self.tuning
        slips = (*self._slips(ydot0, psidot0, delta0, vx0), *self._slips(ydot0, psidot0, delta, vx0),
                 *self._slips(ydot, psidot, delta, vx))
        excited = max(abs(slips[2]) + abs(slips[3]), abs(slips[4]) + abs(slips[5]))
        if excited < t.min_slip or max(map(abs, slips)) > t.max_slip:
            return False
        v = 0.5 * (vx0 + vx)
        z = (ydot0, psidot0, delta0, delta)
        s1, s2 = 1.0 / (G * self.Ts), v / (G * self.Ts)  # residuals as acceleration over g
        x, n = self._x, self._n
        M, EB = self.transition(x, v)
        h1, h2 = _apply(M, z)
        H = [[0.0] * n, [0.0] * n]  # d(scaled residual) / dx
        for j, dM in enumerate(self._stiffness_derivatives(x, v)):
            d1, d2 = _apply(dM, z)
            H[0][j], H[1][j] = d1 * s1, d2 * s2
        if n == 3:  # x[2] = tau / Ts
            du = delta0 - delta
            H[0][2], H[1][2] = EB[0] * du * self.Ts * s1, EB[1] * du * self.Ts * s2
        # the EKF update in plain floats (a 3 x 3 covariance: NumPy's per-call cost would dominate)
        P = self._inflated()
        PHt = [[sum(P[i][k] * H[r][k] for k in range(n)) for r in range(2)] for i in range(n)]  # n x 2
        S00 = sum(H[0][k] * PHt[k][0] for k in range(n)) + t.noise_std ** 2
        S01 = sum(H[0][k] * PHt[k][1] for k in range(n))
        S11 = sum(H[1][k] * PHt[k][1] for k in range(n)) + t.noise_std ** 2
        det = S00 * S11 - S01 * S01
        i00, i01, i11 = S11 / det, -S01 / det, S00 / det
        K = [(r[0] * i00 + r[1] * i01, r[0] * i01 + r[1] * i11) for r in PHt]  # n x 2
        e1, e2 = (ydot - h1) * s1, (psidot - h2) * s2
        x = [x[i] + K[i][0] * e1 + K[i][1] * e2 for i in range(n)]
        x[0], x[1] = min(max(x[0], t.low), t.high), min(max(x[1], t.low), t.high)
        if n == 3:
            x[2] = min(max(x[2], 0.0), t.delay_max / self.Ts)
        self._x = x
        # P - K H P = P - K (P H')': symmetric up to rounding, kept exactly symmetric
        P = [[P[i][j] - K[i][0] * PHt[j][0] - K[i][1] * PHt[j][1] for j in range(n)] for i in range(n)]
        self._P = [[0.5 * (P[i][j] + P[j][i]) for j in range(n)] for i in range(n)]
        self.updates += 1
        return True


def _apply(M, z) -> tuple[float, float]:
    """The 2 x 4 matrix ``M`` (row by row) times the 4-vector ``z``."""
    return (M[0] * z[0] + M[1] * z[1] + M[2] * z[2] + M[3] * z[3],
            M[4] * z[0] + M[5] * z[1] + M[6] * z[2] + M[7] * z[3])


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
