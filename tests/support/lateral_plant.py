"""Pure-Python stand-ins for the BicycleLateral and StepperActuator FMUs, and a closed loop.

The bicycle is the FMU's equations (corrected model, per-tyre Cf/Cr, exact nonlinear global
kinematics ``X' = vx cos psi - ydot sin psi``, ``Y' = vx sin psi + ydot cos psi``), integrated by
RK4 with a fixed substep, plus two disturbances the FMU does not have: a constant lateral force
``F_side`` [N] at the centre of gravity (a road bank or cross wind) and a steering bias [rad]
added to the road-wheel angle. The stepper follows the FMU's rules (docs/fmus.md,
"StepperActuator"): quantum ``q = step_angle / (gear_ratio microsteps)``, nearest step of the
command, at most ``max_step_rate`` microsteps per second with the fractional budget carried.

Loop timing (Gauss-Seidel, as the orchestrator runs a controller before the plant it drives):
at ``t_k = k Ts`` the controller reads the plant outputs and the stepper's angle, its command
holds over ``[t_k, t_k+1)``; every communication step ``h`` the stepper steps first and the
bicycle integrates over ``h`` with the stepper's new angle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

import controllers
from controllers.errors import InfeasibleQPError
from controllers.lateral.bicycle_model import PARAMETER_SETS, BicycleParameters
from controllers.lateral.reference import rectangle_clearance

STEP_ANGLE = math.radians(1.8)


@dataclass(frozen=True)
class StepperParameters:
    gear_ratio: float
    microsteps: int
    max_step_rate: float  # microsteps per second

    @property
    def q(self) -> float:
        return STEP_ANGLE / (self.gear_ratio * self.microsteps)

    @property
    def rate(self) -> float:
        """Largest road-wheel rate [rad/s]."""
        return self.max_step_rate * self.q


#: Recommended actuators (docs/lateral-mpc.md): rate above the controller's delta_rate_max.
STEPPERS = {
    "small_car": StepperParameters(gear_ratio=4.0, microsteps=8, max_step_rate=2000.0),
    "passenger_car": StepperParameters(gear_ratio=16.0, microsteps=16, max_step_rate=5000.0),
}


class Stepper:
    def __init__(self, p: StepperParameters, delta0: float = 0.0):
        self.p = p
        self.steps = round(delta0 / p.q)
        self.budget = 0.0

    @property
    def delta(self) -> float:
        return self.steps * self.p.q

    def do_step(self, delta_cmd: float, h: float) -> float:
        error = round(delta_cmd / self.p.q) - self.steps
        if error == 0:
            self.budget = 0.0
            return self.delta
        budget = self.budget + self.p.max_step_rate * h
        n = min(math.floor(budget), abs(error))
        self.steps += n if error > 0 else -n
        self.budget = 0.0 if n == abs(error) else budget - n
        return self.delta


class Bicycle:
    """The BicycleLateral FMU's equations with a side force and a steering bias; RK4."""

    def __init__(self, p: BicycleParameters, vx: float, substep: float = 1e-3, F_side: float = 0.0,
                 steering_bias: float = 0.0):
        self.p, self.vx, self.substep = p, vx, substep
        self.F_side, self.bias = F_side, steering_bias
        self.state = [0.0] * 6  # y, ydot, psi, psidot, X, Y

    def _rhs(self, s, delta):
        p, vx = self.p, self.vx
        cf, cr = 2.0 * p.Cf, 2.0 * p.Cr
        _, ydot, psi, psidot, _, _ = s
        d = delta + self.bias
        ydd = (-(cf + cr) / (p.m * vx) * ydot + (-vx - (cf * p.lf - cr * p.lr) / (p.m * vx)) * psidot
               + cf / p.m * d + self.F_side / p.m)
        pdd = (-(cf * p.lf - cr * p.lr) / (p.Iz * vx) * ydot - (cf * p.lf**2 + cr * p.lr**2) / (p.Iz * vx) * psidot
               + cf * p.lf / p.Iz * d)
        c, sn = math.cos(psi), math.sin(psi)
        return (ydot, ydd, psidot, pdd, vx * c - ydot * sn, vx * sn + ydot * c)

    def advance(self, delta: float, h: float) -> None:
        n = max(1, round(h / self.substep))
        dt = h / n
        s = self.state
        for _ in range(n):
            k1 = self._rhs(s, delta)
            k2 = self._rhs([a + 0.5 * dt * b for a, b in zip(s, k1)], delta)
            k3 = self._rhs([a + 0.5 * dt * b for a, b in zip(s, k2)], delta)
            k4 = self._rhs([a + dt * b for a, b in zip(s, k3)], delta)
            s = [a + dt / 6.0 * (b1 + 2 * b2 + 2 * b3 + b4) for a, b1, b2, b3, b4 in zip(s, k1, k2, k3, k4)]
        self.state = s

    def outputs(self) -> dict[str, float]:
        return dict(zip(("y", "ydot", "psi", "psidot", "X", "Y"), self.state))


def closed_loop(parameters: dict, vx: float, duration: float, *, plant: BicycleParameters | None = None,
                stepper: StepperParameters | None | str = "default", F_side: float = 0.0,
                steering_bias: float = 0.0, comm_step: float = 0.01, controller_vx=None):
    """Run ``lateral_mpc(parameters)`` against the Python plant; returns (log of arrays, controller).

    ``plant`` defaults to the controller's parameter set; ``stepper="default"`` uses
    :data:`STEPPERS` of that set, ``None`` applies the command directly. ``controller_vx`` (a
    function of t) feeds the controller a speed other than the plant's. The log holds every
    controller output and the plant's signals at the sample times, plus, per communication step,
    ``fine_t``, ``fine_Y``, ``fine_psi``, ``fine_X``, ``fine_delta`` and ``fine_clearance``, and
    ``aborted_at``: the time at which the controller raised InfeasibleQPError (the run stops
    there), or None.
    """
    mpc = controllers.create("lateral_mpc", parameters)
    set_name = mpc.config.parameter_set
    body = plant or PARAMETER_SETS[set_name]
    if stepper == "default":
        stepper = STEPPERS[set_name]
    act = Stepper(stepper) if stepper is not None else None
    car = Bicycle(body, vx, F_side=F_side, steering_bias=steering_bias)
    Ts = mpc.sample_period
    per_sample = round(Ts / comm_step)
    obstacle = mpc.config.obstacle
    rows, fine = [], {k: [] for k in ("t", "Y", "psi", "X", "delta", "clearance")}
    delta, aborted_at = 0.0, None
    for k in range(round(duration / Ts)):
        t = k * Ts
        meas = car.outputs()
        try:
            out = mpc.step(t, dict(meas, vx=controller_vx(t) if controller_vx else vx, delta=delta))
        except InfeasibleQPError:
            aborted_at = t
            break
        rows.append(dict(out, t=t, **meas, delta=delta))
        for j in range(per_sample):
            delta = act.do_step(out["delta_cmd"], comm_step) if act else out["delta_cmd"]
            car.advance(delta, comm_step)
            s = car.state
            fine["t"].append(t + (j + 1) * comm_step)
            fine["Y"].append(s[5])
            fine["psi"].append(s[2])
            fine["X"].append(s[4])
            fine["delta"].append(delta)
            fine["clearance"].append(rectangle_clearance(s[4], s[5], s[2], body.length, body.width, obstacle)
                                     if obstacle is not None else math.inf)
    log = {key: np.array([row[key] for row in rows]) for key in rows[0]}
    log.update({f"fine_{key}": np.array(v) for key, v in fine.items()})
    log["aborted_at"] = aborted_at
    return log, mpc


def lateral_extent(psi: np.ndarray, length: float, width: float) -> np.ndarray:
    """Half of the body's extent in Y when rotated by ``psi``: (L/2)|sin psi| + (W/2)|cos psi|."""
    return 0.5 * length * np.abs(np.sin(psi)) + 0.5 * width * np.abs(np.cos(psi))


def with_stiffness(p: BicycleParameters, factor_f: float = 1.0, factor_r: float = 1.0) -> BicycleParameters:
    return replace(p, Cf=p.Cf * factor_f, Cr=p.Cr * factor_r)


def closed_loop_spectral_radius(parameters: dict, vx: float) -> float:
    """Spectral radius of the linearised loop: unconstrained MPC + estimator + plant at ``vx``.

    Unconstrained, the MPC is the linear law ``delta_k = k_z z_k + k_p delta_{k-1}`` (first row of
    ``-H^-1 q / 2`` with the reference zero); the plant is the controller's own road-frame ZOH
    model at the true speed ``vx`` (no stepper). State ``[x_k, z_k, delta_{k-1}]``.
    """
    from controllers.lateral.bicycle_model import discretise, road_frame_matrices

    mpc = controllers.create("lateral_mpc", parameters)
    c = mpc.config
    op = mpc._operating_point(vx if c.scheduling == "scheduled" else c.vx_lin)
    if op.gain is None:
        raise ValueError("needs the Kalman estimator")
    Nc = c.Nc
    H = op.P[:Nc, :Nc] / 2.0
    k_z = -np.linalg.solve(H, op.GtW @ op.pred.Psi)[0]
    e1 = np.zeros(Nc)
    e1[0] = 1.0
    k_p = np.linalg.solve(H, c.w_ddelta * e1)[0]
    Ap, Bp = discretise(*road_frame_matrices(c.vehicle, vx), c.sample_period)
    C = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]])
    nz = op.aug.nz
    law = np.concatenate([np.zeros(4), k_z, [k_p]])  # delta_k as a function of the state
    T = np.zeros((5 + nz, 5 + nz))
    T[:4, :4] = Ap
    T[:4] += np.outer(Bp[:, 0], law)
    T[4:4 + nz, :4] = op.gain @ C @ Ap
    T[4:4 + nz, 4:4 + nz] = op.F
    T[4:4 + nz] += np.outer(op.Fb + op.gain @ C @ Bp[:, 0], law)
    T[-1] = law
    return float(np.abs(np.linalg.eigvals(T)).max())
