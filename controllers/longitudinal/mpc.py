"""Road-condition-adaptive longitudinal MPC (paper 1), registered as ``longitudinal_mpc``.

Every sample ``Ts`` the controller

1. picks the cost weights ``W1..W4`` from the grade ``theta`` and slip ratio ``s``
   (:mod:`controllers.longitudinal.adaptive_weights`, Tables I and II, eq 12), or uses fixed weights;
2. linearises eq 2 at the measured speed (or once, at a fixed operating point) and builds the
   CARIMA prediction ``y = H x + phi`` (:mod:`controllers.longitudinal.vehicle_model`,
   :mod:`controllers.longitudinal.prediction_model`, :mod:`controllers.longitudinal.carima`);
3. forms the QP of cost (8) (:mod:`controllers.longitudinal.cost`) under the bounds of eq 11
   (:mod:`controllers.longitudinal.constraints`) and solves it with the persistent, warm-started OSQP wrapper
   (:mod:`controllers.qp`);
4. applies ``u_k = u_{k-1} + du_k`` with ``du_k`` the first planned increment.

Reference preview (``reference_preview``): ``False`` (default, the paper's convention as we read
it): the controller receives ``v_ref`` as a scalar each step and assumes it constant over the
prediction horizon (``r = v_ref 1``). ``True``: the reference over the horizon is the road
profile's, ``r_j = v_ref(t_k + j Ts)``, ``j = 1..ny``, from :attr:`LongitudinalMPC.reference_profile`
(a function of time the run's builder takes from the source participant that drives ``v_ref``). First step after :meth:`LongitudinalMPC.reset`: past
speeds are taken equal to the current speed (zero past increments), past input increments are
zero and ``u_{k-1} = u_initial``.

Hard limits: OSQP satisfies the bounds to its tolerance ``eps_abs``; the applied increment and
input are additionally clipped to ``[du_min, du_max]`` and ``[u_min, u_max]`` (a correction of
the order of ``eps_abs``), so the outputs never leave their bounds.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from functools import partial
from typing import Literal

import numpy as np

from controllers.base import ParameterError, Signal, check_ranges
from controllers.errors import PolicyTableError
from controllers.longitudinal.adaptive_weights import (
    GRADE_PRIORITIES,
    GRADE_ROWS_DEG,
    SLIP_PRIORITIES,
    SLIP_ROWS,
    AdaptiveWeights,
    PriorityScores,
    grade_table,
    slip_table,
)
from controllers.longitudinal.constraints import InputBounds, InputConstraints
from controllers.longitudinal.cost import CostBuilder, QuadraticCost
from controllers.longitudinal.prediction_model import ModelStructure, VehiclePredictor
from controllers.longitudinal.vehicle_model import VehicleParameters, speed_derivative
from controllers.qp import _OSQP_INFTY, QPResult, QPSettings, QPSolver, ShiftPlan
from controllers.ranges import INT32_MAX, Range, declared_range, ranged

__all__ = ["LongitudinalMPC", "LongitudinalMPCConfig"]


MAX_HORIZON = 1000  # prediction steps: the dense prediction matrices are ny x nu and ny x ny
_GRADES = Range(-math.pi / 2, math.pi / 2, True, True)  # [rad], the domain of Table I ([-90, 90] deg)


# The ranges the smaller configs declare for the fields passed on to them, by field name.
_bound = partial(declared_range, InputBounds)
_vehicle = partial(declared_range, VehicleParameters)
_solver = partial(declared_range, QPSettings)


@dataclass(frozen=True)
class LongitudinalMPCConfig:
    """Parameters of :class:`LongitudinalMPC` (SI units; see ``docs/longitudinal-mpc.md``).

    Horizons and limits: ``sample_period`` [s], ``ny``, ``nu`` [samples], ``u_min``, ``u_max``
    [m/s^2], ``du_min``, ``du_max`` [m/s^2 per sample], ``u_initial`` [m/s^2] (``u_{k-1}`` at the
    first step). Vehicle (eq 2): ``m`` [kg], ``Cd`` [1], ``rho`` [kg/m^3], ``Af`` [m^2], ``Cr`` [1],
    ``g`` [m/s^2], ``k_beta`` [1], ``v_eps`` [m/s]. Prediction model: ``input_delay_steps``,
    ``actuator_time_constant`` [s], ``linearisation`` (``"every_step"`` at the measured speed and
    current road, or ``"fixed"`` at ``v_lin`` [m/s], ``theta_lin`` [rad], ``s_lin`` [1]). Cost:
    ``cost_form``, ``weights`` (``"adaptive"`` or ``"fixed"``), ``W`` (the fixed weights, sum 1),
    ``Ks``, ``score_LS``, ``score_IM``, ``score_VR``, table rows (interval notation, grade in
    degrees) and priorities (four of LS/IM/VR per row). Solver: OSQP tolerances and limits, the
    warm start switches (``warm_start``; ``warm_start_shift``: from the shifted or the unshifted
    previous plan), and the fallback policy (``accept_inaccurate``; ``max_consecutive_fallbacks``,
    default ``nu``).
    """

    sample_period: float = ranged(0.1, "> 0")
    ny: int = ranged(20, f"[1, {MAX_HORIZON}]", why="the condensed QP's matrices grow with ny^2")
    nu: int = ranged(5, f"[1, {MAX_HORIZON}]")
    u_min: float = ranged(-4.0, _bound("u_min"))
    u_max: float = ranged(3.0, _bound("u_max"))
    du_min: float = ranged(-0.25, _bound("du_min"))
    du_max: float = ranged(0.25, _bound("du_max"))
    u_initial: float = ranged(0.0)
    # vehicle, eq 2
    m: float = ranged(1500.0, _vehicle("m"))
    Cd: float = ranged(0.30, _vehicle("Cd"))
    rho: float = ranged(1.2, _vehicle("rho"))
    Af: float = ranged(2.2, _vehicle("Af"))
    Cr: float = ranged(0.015, _vehicle("Cr"))
    g: float = ranged(9.81, _vehicle("g"))
    k_beta: float = ranged(2.0, _vehicle("k_beta"))
    v_eps: float = ranged(0.1, _vehicle("v_eps"))
    # prediction model
    input_delay_steps: int = ranged(0, declared_range(ModelStructure, "input_delay_steps"))
    actuator_time_constant: float = ranged(0.0, declared_range(ModelStructure, "actuator_time_constant"))
    linearisation: Literal["every_step", "fixed"] = "every_step"
    v_lin: float = ranged(20.0)
    theta_lin: float = ranged(0.0, _GRADES)
    s_lin: float = ranged(0.0, "[-1, 1]")
    # cost
    cost_form: Literal["corrected", "paper"] = "corrected"
    weights: Literal["adaptive", "fixed"] = "adaptive"
    W: tuple[float, ...] = ranged((0.25, 0.25, 0.25, 0.25), "[0, 1]")
    Ks: float = ranged(0.5, "[0, 1]")
    score_LS: float = ranged(1.0, declared_range(PriorityScores, "LS"))
    score_IM: float = ranged(2.0, declared_range(PriorityScores, "IM"))
    score_VR: float = ranged(3.0, declared_range(PriorityScores, "VR"))
    grade_rows_deg: tuple[str, ...] = GRADE_ROWS_DEG
    grade_priorities: tuple[str, ...] = GRADE_PRIORITIES
    slip_rows: tuple[str, ...] = SLIP_ROWS
    slip_priorities: tuple[str, ...] = SLIP_PRIORITIES
    # solver
    eps_abs: float = ranged(1e-5, _solver("eps_abs"))
    eps_rel: float = ranged(1e-5, _solver("eps_rel"))
    max_iter: int = ranged(4000, _solver("max_iter"))
    polish: bool = False
    check_termination: int = ranged(1, _solver("check_termination"))
    warm_start: bool = True
    warm_start_shift: bool = True
    accept_inaccurate: bool = False
    max_consecutive_fallbacks: int | None = ranged(None, f"[0, {INT32_MAX}]")
    # reference over the horizon: held constant (False) or the road profile's (True)
    reference_preview: bool = False

    def __post_init__(self):
        check_ranges(self)
        if not self.nu <= self.ny:
            raise ParameterError(f"nu must be in [1, ny={self.ny}], got {self.nu}", ("nu", "ny"))
        bounds = self.input_bounds  # validates
        if not bounds.u_min <= self.u_initial <= bounds.u_max:
            raise ParameterError(f"u_initial ({self.u_initial}) must lie in [u_min, u_max] = [{self.u_min}, "
                                 f"{self.u_max}]", ("u_initial", "u_min", "u_max"))
        if len(self.W) != 4 or abs(sum(self.W) - 1.0) > 1e-9:
            raise ParameterError(f"W must be 4 weights >= 0 that sum to 1, got {self.W}", ("W",))
        try:
            self.scores
        except ParameterError as exc:
            raise ParameterError(str(exc), ("score_LS", "score_IM", "score_VR")) from None
        _ = (self.vehicle, self.structure, self.qp_settings)  # their own checks (eps_abs and eps_rel not both 0)
        try:
            grade_table(self.grade_rows_deg, self.grade_priorities)
        except PolicyTableError as exc:
            raise ParameterError(f"invalid policy table parameters: {exc}", ("grade_rows_deg",)) from exc
        try:
            slip_table(self.slip_rows, self.slip_priorities)
        except PolicyTableError as exc:
            raise ParameterError(f"invalid policy table parameters: {exc}", ("slip_rows",)) from exc

    @property
    def input_bounds(self) -> InputBounds:
        return InputBounds(self.u_min, self.u_max, self.du_min, self.du_max)

    @property
    def vehicle(self) -> VehicleParameters:
        return VehicleParameters(self.m, self.Cd, self.rho, self.Af, self.Cr, self.g, self.k_beta, self.v_eps)

    @property
    def structure(self) -> ModelStructure:
        return ModelStructure(self.input_delay_steps, self.actuator_time_constant)

    @property
    def scores(self) -> PriorityScores:
        return PriorityScores(self.score_LS, self.score_IM, self.score_VR)

    @property
    def qp_settings(self) -> QPSettings:
        return QPSettings(eps_abs=self.eps_abs, eps_rel=self.eps_rel, max_iter=self.max_iter,
                          polish=self.polish, check_termination=self.check_termination,
                          warm_starting=self.warm_start)


_INPUTS = (
    Signal("v", "m/s", "measured vehicle speed"),
    Signal("v_ref", "m/s", "reference speed, assumed constant over the horizon"),
    Signal("theta", "rad", "road grade, positive uphill"),
    Signal("s", "1", "slip ratio (signed: negative when braking)"),
)
_OUTPUTS = (
    Signal("u", "m/s2", "applied acceleration command u_k = u_{k-1} + du_k"),
    Signal("du", "m/s2", "applied input increment du_k"),
    Signal("v_ref", "m/s", "echo of the reference speed"),
    Signal("theta", "rad", "echo of the road grade"),
    Signal("s", "1", "echo of the slip ratio"),
    Signal("W1", "1", "weight of the speed error"),
    Signal("W2", "1", "weight of the speed increment"),
    Signal("W3", "1", "weight of the input"),
    Signal("W4", "1", "weight of the input increment"),
    Signal("J", "1", "value of cost (8) at the applied plan, constant included"),
    Signal("solve_time", "s", "OSQP's reported solve time (info.solve_time)"),
    Signal("iterations", "1", "OSQP ADMM iterations"),
    Signal("status", "1", "OSQP status value (1 = solved)"),
    Signal("fallback", "1", "1 when the shifted previous plan was applied instead of a solution"),
)


class _FusedFirstOrderQP:
    r"""The QP data of one step for the default model and cost, in a few preallocated operations.

    For the first-order model (no actuator lag, no input delay: the closed form of
    :class:`~controllers.longitudinal.prediction_model.VehiclePredictor`) and the corrected cost, the stacked
    residual ``Z`` of :meth:`CostBuilder.corrected_residual` is a gather from one work vector
    holding ``b_d c_j``, their differences, ``phi_j``, their differences, ``phi_j - v_ref``,
    ``u_{k-1}``, 1 and 0, each multiplied by its ``sqrt(W_i)``. The work vector is computed with the
    same floating-point operations, element by element, as ``VehiclePredictor.predict`` followed
    by ``CostBuilder.corrected_residual``, so ``Z``, ``G = Z'Z``, ``P = 2 S``, ``q = f`` and
    ``c`` are bit for bit those of the reference path (tested); only the number of NumPy calls
    changes (about 15 instead of about 40, which dominate the step time on a small QP; see
    ``docs/longitudinal-mpc.md`` section 10).

    Work vector ``w`` (length ``5 ny + 7``)::

        w[0]                   0
        w[1 : ny+1]            hp_j = b_d c_j                     (H[j, l] = hp_{j-l})
        w[ny+1]                v_k
        w[ny+2 : 2ny+2]        phi_j
        w[2ny+2 : 4ny+3]       w[1 : 2ny+2] - w[0 : 2ny+1]:  hp_j - hp_{j-1} (rows of D H), one
                               unused entry, phi_j - phi_{j-1} with phi_{-1} = v_k (D phi - e_1 v_k)
        w[4ny+3 : 5ny+3]       phi_j - v_ref
        w[5ny+3 : 5ny+7]       u_{k-1}, 1, 1, 0          (scaled by sqrt W3, sqrt W3, sqrt W4, 0)
    """

    def __init__(self, vehicle: VehicleParameters, Ts: float, ny: int, nu: int, constraints: InputConstraints,
                 P_rows: np.ndarray, P_cols: np.ndarray):
        self.vehicle, self.Ts, self.ny, self.nu = vehicle, Ts, ny, nu
        self._powers = np.arange(ny + 1, dtype=float)
        self._pw = np.empty(ny + 1)
        self._c = np.empty(ny + 1)
        self._c1 = np.empty(ny)
        size = 5 * ny + 7
        self._w = np.zeros(size)
        self._scale = np.zeros(size)
        self._scaled = np.empty(size)
        w = self._w
        self._hp = w[1 : ny + 1]
        self._i_v = ny + 1
        self._phi = w[ny + 2 : 2 * ny + 2]
        self._diff_a, self._diff_b = w[1 : 2 * ny + 2], w[0 : 2 * ny + 1]
        self._diff = w[2 * ny + 2 : 4 * ny + 3]
        self._res = w[4 * ny + 3 : 5 * ny + 3]
        self._i_u = 5 * ny + 3
        w[5 * ny + 4] = w[5 * ny + 5] = 1.0
        zero = 5 * ny + 6
        # Z = (w * scale)[idx], rows as CostBuilder stacks them.
        idx = np.full((2 * ny + 2 * nu, nu + 1), zero)
        for j in range(ny):
            for col in range(min(j + 1, nu)):
                idx[j, col] = 1 + (j - col)
                idx[ny + j, col] = 2 * ny + 2 + (j - col)
            idx[j, nu] = 4 * ny + 3 + j
            idx[ny + j, nu] = 2 * ny + 2 + ny + 1 + j
        for i in range(nu):
            idx[2 * ny + i, : i + 1] = 5 * ny + 4
            idx[2 * ny + i, nu] = self._i_u
            idx[2 * ny + nu + i, i] = 5 * ny + 5
        self._idx = idx
        # P = 2 G[:nu, :nu] in the solver's pattern order, then q = f = 2 G[:nu, nu], from G.ravel().
        self._gidx = np.concatenate([P_rows * (nu + 1) + P_cols, np.arange(nu) * (nu + 1) + nu])
        self._vals = np.empty(self._gidx.size)
        self.Px, self.q = self._vals[: P_rows.size], self._vals[P_rows.size :]
        # l, u of InputConstraints.bounds (lu0 - u_{k-1} slope): the du rows are constant, the u rows
        # are u_min - u_{k-1} and u_max - u_{k-1} (slope 1), filled as scalars.
        lu = constraints.bounds(0.0)
        self.l, self.u = lu[0].copy(), lu[1].copy()
        self._l_u, self._u_u = self.l[nu:], self.u[nu:]
        self._u_min, self._u_max = constraints.bounds_.u_min, constraints.bounds_.u_max
        self.W = None

    def set_weights(self, W) -> None:
        s1, s2, s3, s4 = (math.sqrt(w) for w in W)
        ny, sc = self.ny, self._scale
        sc[1 : ny + 1] = s1
        sc[2 * ny + 2 : 3 * ny + 2] = s2
        sc[3 * ny + 3 : 4 * ny + 3] = s2
        sc[4 * ny + 3 : 5 * ny + 3] = s1
        sc[5 * ny + 3] = sc[5 * ny + 4] = s3
        sc[5 * ny + 5] = s4
        self.W = W

    def build(self, v: float, v_prev: float, v_ref: float | np.ndarray, theta: float, s: float, u_prev: float) -> np.ndarray:
        """``G = Z'Z`` of the step (and ``Px``, ``q``, ``l``, ``u`` into their buffers)."""
        # VehiclePredictor.predict, closed form
        a = speed_derivative(v, theta, s, self.vehicle)
        Ts = self.Ts
        aT = a * Ts
        ad = math.exp(aT)
        bd = Ts if abs(aT) < 1e-12 else math.expm1(aT) / a
        c = self._c
        np.power(ad, self._powers, out=self._pw)
        np.add.accumulate(self._pw, out=c)                     # c_j
        np.subtract(c[1:], 1.0, out=self._c1)                 # c_{j+1} - 1
        phi, w = self._phi, self._w
        np.multiply(c[:-1], bd, out=self._hp)                  # hp_j = b_d c_j
        np.multiply(self._c1, v - v_prev, out=phi)             # (c_{j+1} - 1) dy
        np.add(phi, v, out=phi)                                # phi_j
        # CostBuilder.corrected_residual
        w[self._i_v] = v
        np.subtract(self._diff_a, self._diff_b, out=self._diff)
        np.subtract(phi, v_ref, out=self._res)
        w[self._i_u] = u_prev
        np.multiply(w, self._scale, out=self._scaled)
        Z = self._scaled[self._idx]
        G = Z.T.dot(Z)
        np.multiply(G.take(self._gidx), 2.0, out=self._vals)
        self._l_u[...] = self._u_min - u_prev
        self._u_u[...] = self._u_max - u_prev
        return G


class LongitudinalMPC:
    """Longitudinal speed-tracking MPC with road-condition-adaptive weights (module docstring).

    ``fused``: build the QP data with :class:`_FusedFirstOrderQP` (bit for bit the reference
    path's, in fewer NumPy calls). None (default): whenever the configuration allows it (first-order
    model, corrected cost, re-linearisation every step, finite bounds); False: always the
    reference path; True: the fused path or :class:`ParameterError`.
    """

    inputs = _INPUTS
    outputs = _OUTPUTS

    def __init__(self, config: LongitudinalMPCConfig, *, fused: bool | None = None):
        c = config
        self.config = c
        self.sample_period = c.sample_period
        self._vehicle = c.vehicle
        self._structure = c.structure
        self._bounds = c.input_bounds
        self._n, self._m = self._structure.orders
        self._predictor = VehiclePredictor(self._vehicle, c.sample_period, self._structure, c.ny, c.nu)
        self._cost = CostBuilder(c.ny, c.nu)
        self._constraints = InputConstraints(self._bounds, c.nu)
        self._adaptive = (
            AdaptiveWeights(grade_table(c.grade_rows_deg, c.grade_priorities),
                            slip_table(c.slip_rows, c.slip_priorities), c.scores, c.Ks)
            if c.weights == "adaptive" else None
        )
        self._fixed_pm = (self._predictor.matrices(c.v_lin, c.u_initial, c.theta_lin, c.s_lin)
                          if c.linearisation == "fixed" else None)
        self._ones = np.ones(c.ny)
        l, u = self._constraints.bounds(c.u_initial)
        self._qp = QPSolver(np.eye(c.nu), np.zeros(c.nu), self._constraints.A, l, u, c.qp_settings,
                            shift=ShiftPlan(block=1, fill="zero"),
                            max_consecutive_failures=c.max_consecutive_fallbacks,
                            accept_inaccurate=c.accept_inaccurate, warm_start_shift=c.warm_start_shift)
        # Fused per-step path (_FusedFirstOrderQP) for the default model and cost with
        # re-linearisation; bounds small enough that OSQP's infinity clamp never applies.
        b = self._bounds
        eligible = (self._predictor.closed_form and c.cost_form == "corrected" and c.linearisation == "every_step"
                    and max(abs(b.u_min), abs(b.u_max), abs(b.du_min), abs(b.du_max)) <= 1e-3 * _OSQP_INFTY)
        if fused and not eligible:
            raise ParameterError("the fused step needs the default model structure, cost_form 'corrected', "
                                 "linearisation 'every_step' and finite bounds")
        self._fused = (_FusedFirstOrderQP(self._vehicle, c.sample_period, c.ny, c.nu, self._constraints,
                                          self._qp.P_rows, self._qp.P_cols)
                       if eligible and fused is not False else None)
        self.reset()

    # -- life cycle ----------------------------------------------------------------------------
    def reset(self) -> None:
        """Forget the past: histories, last input (back to ``u_initial``) and the QP plan."""
        self._u_prev = self.config.u_initial
        self._y_hist: np.ndarray | None = None
        self._du_hist = np.zeros(max(self._m - 1, self.config.nu))
        self._qp.reset()
        self._hessian_weights = None
        self._v_prev: float | None = None
        self._last_fields: tuple | None = None
        self._last_result: QPResult | None = None

    @property
    def last_result(self) -> QPResult | None:
        """The solver's result of the last step (None before the first step after a reset)."""
        if self._last_result is None and self._last_fields is not None:
            self._last_result = QPResult(*self._last_fields)
        return self._last_result

    def step(self, t: float, inputs: Mapping[str, float]) -> dict[str, float]:
        """One MPC step at sample time ``t`` [s]; see the module docstring."""
        c = self.config
        v, v_ref, theta, s = float(inputs["v"]), float(inputs["v_ref"]), float(inputs["theta"]), float(inputs["s"])
        if not (math.isfinite(v) and math.isfinite(v_ref) and math.isfinite(theta) and math.isfinite(s)):
            raise ValueError(f"inputs must be finite, got v={v}, v_ref={v_ref}, theta={theta}, s={s}")
        W = self._adaptive.weights(theta, s) if self._adaptive is not None else c.W
        r = self._preview(t) if c.reference_preview else None
        if self._fused is not None:
            return self._step_fused(v, v_ref if r is None else r, theta, s, W, v_ref)
        y_past = self._past_outputs(v)
        H, phi = self._predict(v, theta, s, y_past)
        if r is None:
            r = v_ref * self._ones
        cost = self._qp_cost(H, phi, r, v, W)
        self._update_qp(cost, W)
        fields = self._qp.solve_fields(warm_start=c.warm_start)
        self._last_fields, self._last_result = fields, None
        result = self.last_result
        J = self._cost_value(result, cost, H, phi, r, v, W)
        du, u = self._apply(result.x[0])
        self._y_hist = y_past
        self._du_hist[1:] = self._du_hist[:-1]
        self._du_hist[0] = du
        self._u_prev = u
        return {
            "u": u, "du": du, "v_ref": v_ref, "theta": theta, "s": s,
            "W1": W[0], "W2": W[1], "W3": W[2], "W4": W[3], "J": J,
            "solve_time": result.solve_time, "iterations": float(result.iterations),
            "status": float(result.status_val), "fallback": 1.0 if result.fallback else 0.0,
        }

    # Set by the run's builder when reference_preview is on: v_ref as a function of time [s].
    reference_profile: Callable[[float], float] | None = None

    def _preview(self, t: float) -> np.ndarray:
        """``r_j = v_ref(t + j Ts)``, ``j = 1..ny`` (the road profile's reference over the horizon)."""
        profile = self.reference_profile
        if profile is None:
            raise ParameterError("reference_preview needs the reference over the horizon: drive mpc.v_ref from a "
                                 "source participant (the run's builder then hands its profile to the controller)")
        # the times on the nanosecond grid the run's clock uses, so that a step of the profile at
        # t_k + j Ts is taken at that sample and not one ulp early or late
        t_ns, Ts_ns = round(t * 1e9), round(self.config.sample_period * 1e9)
        r = np.array([profile((t_ns + j * Ts_ns) / 1e9) for j in range(1, self.config.ny + 1)], dtype=float)
        if not np.all(np.isfinite(r)):
            raise ValueError(f"the reference over the horizon is not finite at t = {t} s")
        return r

    def _step_fused(self, v: float, v_ref, theta: float, s: float, W, echo: float | None = None) -> dict[str, float]:
        # The same step for the default configuration, with the QP data from _FusedFirstOrderQP
        # (bit for bit those of _predict, _qp_cost and _update_qp) and no per-step objects.
        fq, qp = self._fused, self._qp
        if W != fq.W:
            fq.set_weights(W)
        u_prev = self._u_prev
        G = fq.build(v, v if self._v_prev is None else self._v_prev, v_ref, theta, s, u_prev)
        vals = fq._vals
        nu = fq.nu
        if math.isfinite(vals.dot(vals)):  # every value finite (else the checked update below)
            qp.update_values(fq.q, fq.l, fq.u, fq.Px)
        else:  # the checked update raises as the reference path does (or sends a large, finite QP)
            qp.update(q=fq.q, l=fq.l, u=fq.u, P=2.0 * G[:nu, :nu])
        fields = qp.solve_fields(warm_start=self.config.warm_start)
        self._last_fields, self._last_result = fields, None
        x, fallback = fields[0], fields[7]
        c = float(G[nu, nu])
        J = fields[6] + c if not fallback else QuadraticCost(S=G[:nu, :nu], f=2.0 * G[:nu, nu], c=c).value(x)
        b = self._bounds
        du = min(max(x.item(0), b.du_min), b.du_max)
        u = min(max(u_prev + du, b.u_min), b.u_max)
        du = min(max(u - u_prev, b.du_min), b.du_max)
        self._v_prev = v
        self._u_prev = u
        return {
            "u": u, "du": du, "v_ref": v_ref if echo is None else echo, "theta": theta, "s": s,
            "W1": W[0], "W2": W[1], "W3": W[2], "W4": W[3], "J": J,
            "solve_time": fields[5], "iterations": float(fields[4]),
            "status": float(fields[3]), "fallback": 1.0 if fallback else 0.0,
        }

    # -- pieces ----------------------------------------------------------------------------------
    def _past_outputs(self, v: float) -> np.ndarray:
        if self._y_hist is None:
            return np.full(self._n, v)
        y = np.empty(self._n)
        y[0] = v
        y[1:] = self._y_hist[:-1]
        return y

    def _predict(self, v: float, theta: float, s: float, y_past: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        du_past = self._du_hist[: self._m - 1]
        if self._fixed_pm is not None:
            pm = self._fixed_pm
            return pm.H, pm.P @ du_past - pm.Q @ y_past
        return self._predictor.predict(v, self._u_prev, theta, s, y_past, du_past)

    def _qp_cost(self, H, phi, r, v: float, W) -> QuadraticCost:
        if self.config.cost_form == "corrected":
            return self._cost.corrected(H, phi, r, v, self._u_prev, W)
        return self._cost.paper(H, phi, r, self._du_hist[: self.config.nu], W)

    def _cost_value(self, result: QPResult, cost: QuadraticCost, H, phi, r, v: float, W) -> float:
        # Cost (8) (corrected reading) at the applied plan. For a solved corrected-form QP, OSQP's
        # objective 1/2 x'Px + q'x = x'Sx + f'x already holds it up to the constant c.
        if self.config.cost_form == "corrected":
            return result.obj_val + cost.c if not result.fallback else cost.value(result.x)
        return self._cost.corrected(H, phi, r, v, self._u_prev, W).value(result.x)

    def _update_qp(self, cost: QuadraticCost, W) -> None:
        # The Hessian depends only on H and W: with a fixed linearisation, skip the (refactorising)
        # P update while the weights stay the same.
        unchanged = self._fixed_pm is not None and W == self._hessian_weights
        P = None if unchanged else 2.0 * cost.S
        self._hessian_weights = W
        l, u = self._constraints.bounds(self._u_prev)
        self._qp.update(q=cost.f, l=l, u=u, P=P)

    def _apply(self, du_planned: float) -> tuple[float, float]:
        # Clip the increment, then the input, then the increment again: both stay exactly within
        # their bounds (the last clip only removes a rounding error of u - u_prev).
        b = self._bounds
        du = min(max(float(du_planned), b.du_min), b.du_max)
        u = min(max(self._u_prev + du, b.u_min), b.u_max)
        return min(max(u - self._u_prev, b.du_min), b.du_max), u
