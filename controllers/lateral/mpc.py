"""Lateral lane-change / obstacle-avoidance MPC (paper 2), registered as ``lateral_mpc``.

Every sample ``Ts`` the controller

1. picks the model: the road-frame bicycle model (:mod:`controllers.lateral.bicycle_model`) discretised by
   an exact ZOH at the measured ``vx`` (``scheduling: scheduled``) or once at ``vx_lin``
   (``fixed``), together with its augmented estimator model, Kalman gain and condensed prediction
   (all cached by operating speed);
2. estimates the state and the disturbances from the measured ``Y`` and ``psi``
   (:mod:`controllers.lateral.estimator`; or, with ``estimator: none``, takes the measured
   ``[Y, ydot, psi, psidot]`` as the state);
3. previews the lane-change / obstacle reference and the soft lateral bounds at
   ``X_i = X + vx i Ts`` (:mod:`controllers.lateral.reference`);
4. solves the condensed QP in the steering angles (:mod:`controllers.lateral.qp`) with the
   persistent, warm-started OSQP wrapper :class:`controllers.qp.QPSolver` (per step only ``q``,
   ``l``, ``u``; the values of ``P`` and ``A`` only when the model changes);
5. applies the first planned angle ``delta_0``, clipped exactly to the rate and angle bounds.

Defaults that scale with the car (steering limits, lane width, manoeuvre and obstacle geometry)
are ``None`` in the configuration and taken from :data:`SET_DEFAULTS` for the chosen
``parameter_set``; :attr:`LateralMPCConfig.resolved` holds the values in use. See
``docs/lateral-mpc.md``.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Mapping
from dataclasses import dataclass, fields
from functools import cached_property, partial
from typing import Any, ClassVar, Literal

import numpy as np

from controllers.base import ParameterError, Signal, range_problems, several_problems
from controllers.lateral.adaptation import NOMINAL, StiffnessAdaptation
from controllers.lateral.bicycle_model import (
    PARAMETER_SETS,
    BicycleParameters,
    DiscreteModel,
    DiscreteModelCache,
)
from controllers.lateral.estimator import AugmentedModel, KalmanCovariances, augment, kalman_gain
from controllers.lateral.qp import CondensedPrediction, LateralQP
from controllers.lateral.reference import (
    NO_OBSTACLE_CLEARANCE,
    LaneTransition,
    LateralReference,
    Obstacle,
    Road,
    rectangle_clearance,
)
from controllers.lateral.stiffness_estimator import EstimatorTuning
from controllers.qp import QPResult, QPSettings, QPSolver
from controllers.ranges import INT32_MAX, declared_range, ranged

__all__ = ["PAPER_WEIGHTS", "SET_DEFAULTS", "LateralMPC", "LateralMPCConfig"]

#: Paper 2's output weights (2, 2, 3) on [X, Y, heading] mapped to this model: X is not a
#: controlled variable here (the speed is given), so its weight has no counterpart; Y -> Y (2),
#: heading -> psi (3); no yaw-rate output (0). The MPC toolbox's default weights for the
#: manipulated variable: rate 0.1, level 0.
PAPER_WEIGHTS = {"w_Y": 2.0, "w_psi": 3.0, "w_psidot": 0.0, "w_ddelta": 0.1, "w_delta": 0.0}

#: Defaults of the fields left ``None``, per parameter set (units: rad, rad/s, m).
SET_DEFAULTS: dict[str, dict[str, float]] = {
    "passenger_car": {"delta_max": 0.5, "delta_rate_max": 0.5, "lane_width": 4.0, "lane_change_X_start": 20.0,
                      "lane_change_length": 50.0, "obstacle_X": 50.0, "detection_distance": 30.0,
                      "min_clearance": 0.5},
    "small_car": {"delta_max": 0.35, "delta_rate_max": 1.5, "lane_width": 1.0, "lane_change_X_start": 2.0,
                  "lane_change_length": 6.0, "obstacle_X": 12.0, "detection_distance": 7.0,
                  "min_clearance": 0.05},
}


MAX_STIFFNESS_MODELS = 16  # model caches kept per estimated stiffness (the operating points: 64)
MAX_HORIZON = 1000  # prediction steps: the condensed QP's matrices are about 4N x 4N


# The ranges the smaller configs declare for the fields passed on to them, by field name.
_car = partial(declared_range, BicycleParameters)
_obstacle = partial(declared_range, Obstacle)
_kalman = partial(declared_range, KalmanCovariances)
_tuning = partial(declared_range, EstimatorTuning)
_solver = partial(declared_range, QPSettings)


@dataclass(frozen=True)
class LateralMPCConfig:
    """Parameters of :class:`LateralMPC` (SI units; table in ``docs/lateral-mpc.md``).

    ``None`` means "the parameter set's value": the vehicle overrides (``m``, ``Iz``, ``lf``,
    ``lr``, ``Cf``, ``Cr`` per tyre, ``car_length``, ``car_width``) fall back to
    :data:`~controllers.lateral.bicycle_model.PARAMETER_SETS`, the others to :data:`SET_DEFAULTS`, the
    obstacle's size to the car's, ``safe_zone_half_length`` to the obstacle's length, ``safe_zone_half_width`` to the
    lane width, ``target_lane`` to ``start_lane + 1`` and ``obstacle_lane`` to ``start_lane``.
    """

    RENAMED: ClassVar[dict[str, tuple[str, str]]] = {
        "safe_zone_x": ("safe_zone_half_length", "a half size: the zone is |X - X_obs| <= safe_zone_half_length"),
        "safe_zone_y": ("safe_zone_half_width", "a half size: the zone is |Y - Y_obs| <= safe_zone_half_width"),
    }

    sample_period: float = ranged(0.1, "> 0")
    parameter_set: Literal["passenger_car", "small_car"] = "passenger_car"
    m: float | None = ranged(None, _car("m"))
    Iz: float | None = ranged(None, _car("Iz"))
    lf: float | None = ranged(None, _car("lf"))
    lr: float | None = ranged(None, _car("lr"))
    Cf: float | None = ranged(None, _car("Cf"))
    Cr: float | None = ranged(None, _car("Cr"))
    car_length: float | None = ranged(None, _car("length"))
    car_width: float | None = ranged(None, _car("width"))
    # horizons and cost
    N: int = ranged(20, f"[1, {MAX_HORIZON}]", why="the condensed QP's matrices grow with N^2")
    Nc: int = ranged(10, f"[1, {MAX_HORIZON}]")
    weights_preset: Literal["paper", "custom"] = "paper"
    w_Y: float = ranged(2.0, ">= 0")
    w_psi: float = ranged(3.0, ">= 0")
    w_psidot: float = ranged(0.0, ">= 0")
    w_ddelta: float = ranged(0.1, ">= 0")
    w_delta: float = ranged(0.0, ">= 0")
    slack_weight: float = ranged(100.0, "> 0")
    slack_weight_linear: float = ranged(0.0, ">= 0")
    # steering limits
    delta_max: float | None = ranged(None, "> 0")
    delta_rate_max: float | None = ranged(None, "> 0")
    delta_initial: float = ranged(0.0)
    # road and manoeuvre
    scenario: Literal["lane_keep", "lane_change", "obstacle"] = "lane_change"
    lane_width: float | None = ranged(None, declared_range(Road, "lane_width"))
    lanes: int = ranged(2, declared_range(Road, "lanes"))
    start_lane: int = ranged(0, declared_range(Road, "start_lane"))
    target_lane: int | None = ranged(None, declared_range(Road, "start_lane"))
    lane_change_X_start: float | None = ranged(None, declared_range(LaneTransition, "X_start"))
    lane_change_length: float | None = ranged(None, declared_range(LaneTransition, "length"))
    transition: Literal["quintic", "cosine"] = "quintic"
    boundary_margin: float = ranged(0.0, ">= 0")
    obstacle_X: float | None = ranged(None, _obstacle("X"))
    obstacle_lane: int | None = ranged(None, declared_range(Road, "start_lane"))
    obstacle_length: float | None = ranged(None, _obstacle("length"))
    obstacle_width: float | None = ranged(None, _obstacle("width"))
    safe_zone_half_length: float | None = ranged(None, _obstacle("safe_half_length"))
    safe_zone_half_width: float | None = ranged(None, _obstacle("safe_half_width"))
    detection_distance: float | None = ranged(None, _obstacle("detection_distance"))
    min_clearance: float | None = ranged(None, ">= 0")
    # model scheduling
    scheduling: Literal["fixed", "scheduled"] = "scheduled"
    vx_lin: float = ranged(1.0, "> 0")
    vx_resolution: float = ranged(0.01, ">= 0")
    vx_min: float = ranged(0.1, "> 0")
    # estimator
    estimator: Literal["kalman", "none"] = "kalman"
    disturbance_model: Literal["steering_and_heading", "heading"] = "steering_and_heading"
    kf_q_state: float = ranged(1e-8, _kalman("q_state"))
    kf_q_steering: float = ranged(1e-6, _kalman("q_steering"))
    kf_q_heading: float = ranged(1e-6, _kalman("q_heading"))
    kf_r_Y: float = ranged(1e-4, _kalman("r_Y"))
    kf_r_psi: float = ranged(1e-4, _kalman("r_psi"))
    delta_source: Literal["command", "measured"] = "command"
    # stiffness adaptation (docs/lateral-mpc.md, "Adaptive stiffness")
    adaptation: Literal["none", "stiffness"] = "none"
    stiffness_resolution: float = ranged(0.02, "(0, 0.5]", why="a relative step")
    est_forgetting: float = ranged(0.995, _tuning("forgetting"))
    est_initial_std: float = ranged(0.5, _tuning("initial_std"))
    est_noise_std: float = ranged(0.002, _tuning("noise_std"))
    est_min_slip: float = ranged(2e-3, _tuning("min_slip"))
    est_max_slip: float = ranged(0.08, _tuning("max_slip"))
    est_low: float = ranged(0.5, _tuning("low"))
    est_high: float = ranged(2.0, _tuning("high"))
    est_min_updates: int = ranged(5, _tuning("min_updates"))
    est_trust_std: float = ranged(0.1, _tuning("trust_std"))
    est_delay_max: float = ranged(0.05, _tuning("delay_max"))
    est_delay_initial_std: float = ranged(0.02, _tuning("delay_initial_std"))
    # solver
    eps_abs: float = ranged(1e-5, _solver("eps_abs"))
    eps_rel: float = ranged(1e-5, _solver("eps_rel"))
    max_iter: int = ranged(4000, _solver("max_iter"))
    polish: bool = False
    check_termination: int = ranged(1, _solver("check_termination"))
    alpha: float = ranged(1.0, _solver("alpha"))
    warm_start: bool = True
    accept_inaccurate: bool = False
    max_consecutive_fallbacks: int | None = ranged(None, f"[0, {INT32_MAX}]")

    def __post_init__(self):
        problems = self._problems()
        if problems:
            raise several_problems(problems, "invalid lateral_mpc parameters: ")

    def _problems(self) -> list[tuple[tuple[str, ...], str]]:
        """(the parameters, the message) of every problem: first the fields outside their ranges,
        then (when every field is in range) how they fit together."""
        p = [((name,), message) for name, message in range_problems(self)]
        if p:
            return p
        if not self.Nc <= self.N:
            p.append((("Nc", "N"), f"Nc must be in [1, N={self.N}], got {self.Nc}"))
        if self.weights_preset == "paper":
            changed = [k for k, v in PAPER_WEIGHTS.items() if getattr(self, k) != v]
            if changed:
                p.append((tuple(changed), f"{', '.join(changed)} differ from the paper preset: set weights_preset: "
                                          f"custom"))
        if self.w_Y + self.w_psi + self.w_psidot <= 0:
            p.append((("w_Y", "w_psi", "w_psidot"), "at least one output weight must be > 0"))
        r = self.resolved
        if abs(self.delta_initial) > r["delta_max"]:
            p.append((("delta_initial", "delta_max"),
                      f"|delta_initial| ({self.delta_initial}) must be <= delta_max ({r['delta_max']})"))
        if self.scenario == "lane_change" and r["target_lane"] == self.start_lane:
            p.append((("target_lane", "start_lane"), "the lane change needs target_lane != start_lane"))
        if self.adaptation == "stiffness" and not self.est_delay_max < self.sample_period:
            p.append((("est_delay_max", "sample_period"),
                      f"est_delay_max ({self.est_delay_max} s) must be below sample_period ({self.sample_period} s)"))
        checks = [(lambda: self.road, ("start_lane", "lanes")), (lambda: self.qp_settings, ("eps_abs", "eps_rel")),
                  (lambda: self.estimator_tuning, ("est_min_slip", "est_max_slip")),
                  (lambda: self.lane_change, ("target_lane", "lanes")),
                  (lambda: self.obstacle, ("obstacle_lane", "lanes")), (self._road_fits, ("lanes", "lane_width"))]
        for check, names in checks:
            try:
                check()
            except ValueError as exc:  # ParameterError is a ValueError
                p.append((names, str(exc)))
        return p

    def _road_fits(self) -> None:
        LateralReference(self.road, self.resolved["car_width"], "lane_keep", boundary_margin=self.boundary_margin)
        o = self.obstacle
        if o is not None and self.lanes == 1 and abs(o.Y) <= o.safe_half_width:
            raise ValueError("the obstacle blocks a one-lane road: there is no lane to pass in")

    @cached_property
    def resolved(self) -> dict[str, Any]:
        """Every ``None`` field replaced by the value in use (class docstring)."""
        values = {f.name: getattr(self, f.name) for f in fields(self)}
        base = PARAMETER_SETS[self.parameter_set]
        for name in ("m", "Iz", "lf", "lr", "Cf", "Cr"):
            values[name] = getattr(base, name) if values[name] is None else values[name]
        values["car_length"] = base.length if self.car_length is None else self.car_length
        values["car_width"] = base.width if self.car_width is None else self.car_width
        for name, value in SET_DEFAULTS[self.parameter_set].items():
            if values[name] is None:
                values[name] = value
        values["target_lane"] = self.start_lane + 1 if self.target_lane is None else self.target_lane
        values["obstacle_lane"] = self.start_lane if self.obstacle_lane is None else self.obstacle_lane
        values["obstacle_length"] = values["car_length"] if self.obstacle_length is None else self.obstacle_length
        values["obstacle_width"] = values["car_width"] if self.obstacle_width is None else self.obstacle_width
        values["safe_zone_half_length"] = values["obstacle_length"] if self.safe_zone_half_length is None else self.safe_zone_half_length
        values["safe_zone_half_width"] = values["lane_width"] if self.safe_zone_half_width is None else self.safe_zone_half_width
        return values

    @property
    def vehicle(self) -> BicycleParameters:
        r = self.resolved
        return BicycleParameters(r["m"], r["Iz"], r["lf"], r["lr"], r["Cf"], r["Cr"], r["car_length"], r["car_width"])

    @property
    def road(self) -> Road:
        return Road(self.resolved["lane_width"], self.lanes, self.start_lane)

    @property
    def lane_change(self) -> LaneTransition | None:
        if self.scenario != "lane_change":
            return None
        r, road = self.resolved, self.road
        return LaneTransition(r["lane_change_X_start"], r["lane_change_length"], road.centre(self.start_lane),
                              road.centre(r["target_lane"]), self.transition)

    @property
    def obstacle(self) -> Obstacle | None:
        if self.scenario != "obstacle":
            return None
        r = self.resolved
        return Obstacle(r["obstacle_X"], self.road.centre(r["obstacle_lane"]), r["obstacle_length"],
                        r["obstacle_width"], r["safe_zone_half_length"], r["safe_zone_half_width"], r["detection_distance"])

    @property
    def covariances(self) -> KalmanCovariances:
        return KalmanCovariances(self.kf_q_state, self.kf_q_steering, self.kf_q_heading, self.kf_r_Y, self.kf_r_psi)

    @property
    def estimator_tuning(self) -> EstimatorTuning:
        try:
            return EstimatorTuning(self.est_forgetting, self.est_initial_std, self.est_noise_std, self.est_min_slip,
                                   self.est_max_slip, self.est_low, self.est_high, self.est_min_updates,
                                   self.est_trust_std, self.est_delay_max, self.est_delay_initial_std)
        except ValueError as exc:
            raise ParameterError(f"est_*: {exc}") from exc

    @property
    def qp_settings(self) -> QPSettings:
        return QPSettings(eps_abs=self.eps_abs, eps_rel=self.eps_rel, max_iter=self.max_iter,
                          polish=self.polish, check_termination=self.check_termination,
                          alpha=self.alpha, warm_starting=self.warm_start)


_INPUTS = (
    Signal("y", "m", "integral of the body-frame lateral velocity (plant output; not used, see docs)"),
    Signal("ydot", "m/s", "body-frame lateral velocity (used only with estimator: none)"),
    Signal("psi", "rad", "yaw angle (measured output)"),
    Signal("psidot", "rad/s", "yaw rate (used only with estimator: none)"),
    Signal("X", "m", "global X position (reference preview)"),
    Signal("Y", "m", "global Y position = lateral position on the road (measured output)"),
    Signal("vx", "m/s", "longitudinal speed (> 0)", start=1.0),
    Signal("delta", "rad", "actual road-wheel angle (used only with delta_source: measured)"),
)
_OUTPUTS = (
    Signal("delta_cmd", "rad", "commanded road-wheel angle delta_k = delta_{k-1} + ddelta_k"),
    Signal("ddelta", "rad", "applied steering increment"),
    Signal("y_ref", "m", "lateral position reference Y_ref at the current X"),
    Signal("psi_ref", "rad", "heading reference at the current X"),
    Signal("clearance", "m", "signed distance body-obstacle now (1e6 without an obstacle)", start=NO_OBSTACLE_CLEARANCE),
    Signal("clearance_min", "m", "smallest clearance since reset (1e6 without an obstacle)",
           start=NO_OBSTACLE_CLEARANCE),
    Signal("slack", "m", "slack of the soft lateral constraints in the applied plan"),
    Signal("J", "1", "QP cost at the applied plan, constant included"),
    Signal("solve_time", "s", "OSQP's reported solve time (info.solve_time)"),
    Signal("iterations", "1", "OSQP ADMM iterations"),
    Signal("status", "1", "OSQP status value (1 = solved)"),
    Signal("fallback", "1", "1 when the shifted previous plan was applied instead of a solution"),
    Signal("d_delta", "rad", "estimated steering-bias disturbance (0 if not modelled)"),
    Signal("d_psi", "rad", "estimated heading output disturbance"),
    Signal("vx_model", "m/s", "speed the prediction model is linearised at"),
    Signal("Cf_model", "N/rad", "front cornering stiffness per tyre of the prediction model"),
    Signal("Cr_model", "N/rad", "rear cornering stiffness per tyre of the prediction model"),
    Signal("Cf_est", "N/rad", "estimated front cornering stiffness per tyre (nominal with adaptation: none)"),
    Signal("Cr_est", "N/rad", "estimated rear cornering stiffness per tyre (nominal with adaptation: none)"),
    Signal("stiffness_trusted", "1", "1 once the stiffness estimate is trusted and used (adaptation: stiffness)"),
)


@dataclass(frozen=True)
class _AngleShift:
    """Warm-start shift of ``[delta_0..delta_{Nc-1}, s]``: drop ``delta_0``, repeat the last, keep ``s``."""

    Nc: int
    block: int = 1

    def __call__(self, x: np.ndarray) -> np.ndarray:
        out = x.copy()
        out[: self.Nc - 1] = x[1: self.Nc]
        return out


@dataclass(frozen=True, eq=False)
class _OperatingPoint:
    """Everything that depends on the model speed: model, estimator gain, prediction, QP matrices.

    ``F = (I - M C) A`` and ``Fb = (I - M C) B`` fuse the time and measurement updates of the
    estimator when the model did not change since the last step.
    """

    model: DiscreteModel
    aug: AugmentedModel
    gain: np.ndarray | None
    F: np.ndarray | None
    Fb: np.ndarray | None
    pred: CondensedPrediction
    GtW: np.ndarray
    P: np.ndarray
    A: np.ndarray


class LateralMPC:
    """Lateral MPC steering a bicycle model along a lane change or around an obstacle."""

    inputs = _INPUTS
    outputs = _OUTPUTS

    def __init__(self, config: LateralMPCConfig):
        c = config
        self.config = c
        self.sample_period = c.sample_period
        r = c.resolved
        self._delta_max, self._ddelta_max = r["delta_max"], r["delta_rate_max"] * c.sample_period
        self._models = DiscreteModelCache(c.vehicle, c.sample_period, c.vx_resolution, c.vx_min)
        self._model_caches: dict[tuple[float, float], DiscreteModelCache] = {NOMINAL: self._models}
        self._ops: OrderedDict[tuple[float, tuple[float, float]], _OperatingPoint] = OrderedDict()
        self._adaptation = (StiffnessAdaptation(c.vehicle, c.sample_period, c.estimator_tuning, c.stiffness_resolution)
                            if c.adaptation == "stiffness" else None)
        weights = [c.w_Y, c.w_psi] + ([c.w_psidot] if c.w_psidot > 0 else [])
        self._qpdef = LateralQP(c.N, c.Nc, weights, c.w_ddelta, c.w_delta, c.slack_weight, c.slack_weight_linear)
        self._obstacle = c.obstacle
        self._car = (r["car_length"], r["car_width"])
        self._nominal_stiffness = (r["Cf"], r["Cr"])  # [N/rad per tyre], the model's without adaptation
        self._reference = LateralReference(c.road, r["car_width"], c.scenario, c.lane_change, self._obstacle,
                                           c.transition, r["min_clearance"], c.boundary_margin)
        op = self._operating_point(c.vx_lin)
        self._n_t = len(weights)
        self._r = np.zeros(c.N * self._n_t)
        zeros_l = np.zeros(self._qpdef.m)
        self._qp = QPSolver(self._qpdef.P_sparse(op.pred), np.zeros(self._qpdef.n), self._qpdef.A_sparse(op.pred),
                            zeros_l, zeros_l + 1.0, c.qp_settings, shift=_AngleShift(c.Nc),
                            max_consecutive_failures=c.max_consecutive_fallbacks if c.max_consecutive_fallbacks
                            is not None else c.Nc, accept_inaccurate=c.accept_inaccurate)
        self._op_in_qp = op
        self.reset()

    # -- model per operating speed ---------------------------------------------------------------
    def _tracked_rows(self, aug: AugmentedModel) -> np.ndarray:
        # Y and the model heading psi = psi_meas - d_psi (not the measured heading: its steady
        # value includes the crab angle a side disturbance needs; docs, "Offset-free tracking")
        rows = [np.eye(aug.nz)[0], np.eye(aug.nz)[2]]
        if self.config.w_psidot > 0:
            rows.append(np.eye(aug.nz)[3])
        return np.array(rows)

    def _operating_point(self, vx: float, stiffness: tuple[float, float] = NOMINAL) -> _OperatingPoint:
        """The operating point at speed ``vx`` [m/s] and the stiffness ratios ``stiffness``."""
        c = self.config
        speed = self._models.operating_speed(vx)
        key = (speed, stiffness)
        op = self._ops.get(key)
        if op is not None:
            self._ops.move_to_end(key)
            return op
        models = self._model_caches.get(stiffness)
        if models is None:
            models = self._model_caches[stiffness] = DiscreteModelCache(
                self._adaptation.vehicle(stiffness), c.sample_period, c.vx_resolution, c.vx_min)
            if len(self._model_caches) > MAX_STIFFNESS_MODELS:  # the oldest estimate's, never the nominal
                del self._model_caches[next(k for k in self._model_caches if k != NOMINAL)]
        model = models(speed)
        aug = augment(model.Ad, model.Bd, c.disturbance_model)
        gain = F = Fb = None
        if c.estimator == "kalman":
            gain = kalman_gain(aug, c.covariances)
            I_MC = np.eye(aug.nz) - gain @ aug.C
            F, Fb = I_MC @ aug.A, (I_MC @ aug.B)[:, 0]
        pred = CondensedPrediction.build(aug.A, aug.B, self._tracked_rows(aug), c.N, c.Nc)
        op = _OperatingPoint(model, aug, gain, F, Fb, pred, self._qpdef.GtW(pred), self._qpdef.P(pred),
                             self._qpdef.A(pred))
        self._ops[key] = op
        if len(self._ops) > self._models.max_entries:
            self._ops.popitem(last=False)
        return op

    # -- life cycle ----------------------------------------------------------------------------
    def reset(self) -> None:
        """Forget the estimate, the last command (back to ``delta_initial``), the plan, the detection."""
        self._z: np.ndarray | None = None
        self._op_prev: _OperatingPoint | None = None
        self._delta_prev = self.config.delta_initial
        self._clearance_min = NO_OBSTACLE_CLEARANCE
        self._reference.reset()
        self._qp.reset()
        if self._adaptation is not None:
            self._adaptation.reset()
        self.last_result: QPResult | None = None

    def step(self, t: float, inputs: Mapping[str, float]) -> dict[str, float]:
        """One MPC step at sample time ``t`` [s]; see the module docstring."""
        c = self.config
        Y, ydot, psi, psidot, X, vx = (float(inputs[k]) for k in ("Y", "ydot", "psi", "psidot", "X", "vx"))
        if not all(map(math.isfinite, (Y, ydot, psi, psidot, X, vx))):
            raise ValueError(f"inputs must be finite, got Y={Y}, ydot={ydot}, psi={psi}, psidot={psidot}, "
                             f"X={X}, vx={vx}")
        if not vx > 0:
            raise ValueError(f"vx must be > 0 (the bicycle model has 1/vx terms), got {vx}")
        # the measured angle is read only where it is used: by the adaptation, or by the Kalman
        # filter from the second step on
        needed = self._adaptation is not None or (c.estimator == "kalman" and self._z is not None)
        u_held = self._held_steering(inputs) if needed else self._delta_prev
        stiffness = NOMINAL if self._adaptation is None else self._adaptation.update(ydot, psidot, u_held, vx)
        op = self._operating_point(vx if c.scheduling == "scheduled" else c.vx_lin, stiffness)
        z = self._estimate(op, Y, ydot, psi, psidot, u_held)
        preview = self._reference.preview(X, vx, c.sample_period, c.N)
        r = self._r
        r[0::self._n_t] = preview.Y_ref
        r[1::self._n_t] = preview.psi_ref
        if self._n_t > 2:
            r[2::self._n_t] = preview.psidot_ref
        d_delta = float(z[op.aug.steering]) if op.aug.steering is not None else 0.0
        vec = self._qpdef.vectors(op.pred, op.GtW, z, self._delta_prev, r, preview.Y_lo, preview.Y_hi,
                                  self._ddelta_max, self._delta_max, d_delta)
        if op is not self._op_in_qp:
            self._qp.update(q=vec.q, l=vec.l, u=vec.u, P=op.P, A=op.A)
            self._op_in_qp = op
        else:
            self._qp.update(q=vec.q, l=vec.l, u=vec.u)
        result = self._qp.solve(warm_start=c.warm_start)
        self.last_result = result
        x = result.x
        J = result.obj_val + vec.c if not result.fallback else float(0.5 * x @ op.P @ x + vec.q @ x + vec.c)
        ddelta, delta = self._apply(x[0] - self._delta_prev)
        clearance = self._clearance(X, Y, psi)
        self._z, self._op_prev, self._delta_prev = z, op, delta
        h = op.aug.heading
        return {
            "delta_cmd": delta, "ddelta": ddelta, "y_ref": preview.now[0], "psi_ref": preview.now[1],
            "clearance": clearance, "clearance_min": self._clearance_min, "slack": float(max(x[c.Nc], 0.0)),
            "J": J, "solve_time": result.solve_time, "iterations": float(result.iterations),
            "status": float(result.status_val), "fallback": 1.0 if result.fallback else 0.0,
            "d_delta": d_delta,
            "d_psi": float(z[h]), "vx_model": op.model.vx, **self._stiffness_outputs(stiffness),
        }

    # -- pieces ----------------------------------------------------------------------------------
    def _held_steering(self, inputs: Mapping[str, float]) -> float:
        """The steering [rad] held over the last interval: the last command, or the measured angle."""
        if self.config.delta_source == "command":
            return self._delta_prev
        u = float(inputs["delta"])
        if not math.isfinite(u):
            raise ValueError(f"the measured delta must be finite, got {u}")
        return u

    def _stiffness_outputs(self, stiffness: tuple[float, float]) -> dict[str, float]:
        Cf, Cr = self._nominal_stiffness
        if self._adaptation is None:
            return {"Cf_model": Cf, "Cr_model": Cr, "Cf_est": Cf, "Cr_est": Cr, "stiffness_trusted": 0.0}
        Cf_est, Cr_est = self._adaptation.estimator.stiffness
        return {"Cf_model": Cf * stiffness[0], "Cr_model": Cr * stiffness[1], "Cf_est": Cf_est, "Cr_est": Cr_est,
                "stiffness_trusted": float(self._adaptation.adopted)}

    def _estimate(self, op: _OperatingPoint, Y, ydot, psi, psidot, u: float) -> np.ndarray:
        measured = np.zeros(op.aug.nz)
        measured[:4] = (Y, ydot, psi, psidot)
        if op.gain is None:  # estimator: none, the measured state, no disturbance
            return measured
        if self._z is None:  # first step: start from the measured state, no disturbance
            return measured
        prev = self._op_prev
        if prev is op:  # z = (I - MC)(A z + B u) + M y
            return op.F @ self._z + op.Fb * u + op.gain @ np.array([Y, psi])
        prior = prev.aug.A @ self._z + prev.aug.B[:, 0] * u  # the model of the last interval
        innovation = np.array([Y, psi]) - op.aug.C @ prior
        return prior + op.gain @ innovation

    def _apply(self, ddelta_planned: float) -> tuple[float, float]:
        # Clip the increment, then the angle, then the increment again (as the longitudinal MPC):
        # both stay exactly within their bounds.
        dm, am, prev = self._ddelta_max, self._delta_max, self._delta_prev
        ddelta = min(max(float(ddelta_planned), -dm), dm)
        delta = min(max(prev + ddelta, -am), am)
        return min(max(delta - prev, -dm), dm), delta

    def _clearance(self, X: float, Y: float, psi: float) -> float:
        if self._obstacle is None:
            return NO_OBSTACLE_CLEARANCE
        value = rectangle_clearance(X, Y, psi, *self._car, self._obstacle)
        self._clearance_min = min(self._clearance_min, value)
        return value
