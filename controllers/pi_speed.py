"""A PI speed controller with anti-windup, the demo controller of the longitudinal plant.

    e_k = v_ref,k - v_k
    u_k = sat( Kp e_k + I_k + u_ff,k ),   I_{k+1} = I_k + Ki Ts e_k   (only while u is not saturated)

with the optional grade feed-forward u_ff = g sin(theta) [m/s^2] that cancels the slope force of
the point-mass model. Output ``u`` is the commanded acceleration [m/s^2].
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from controllers.base import ParameterError, Signal, check_ranges
from controllers.ranges import ranged


@dataclass(frozen=True)
class PISpeedConfig:
    """Parameters of :class:`PISpeedController` (SI units); ``u_min = -inf`` or ``u_max = inf``
    leaves that side unsaturated."""

    sample_period: float = ranged(0.1, "> 0")         # [s]
    kp: float = ranged(0.8, ">= 0")                   # [1/s], (m/s^2) per (m/s)
    ki: float = ranged(0.15, ">= 0")                  # [1/s^2]
    u_min: float = ranged(-4.0, "[-inf, inf)")        # [m/s^2]
    u_max: float = ranged(3.0, "(-inf, inf]")         # [m/s^2]
    grade_feedforward: bool = True
    g: float = ranged(9.81, "> 0")                    # [m/s^2]

    def __post_init__(self):
        check_ranges(self)
        if self.u_min >= self.u_max:
            raise ParameterError(f"u_min ({self.u_min}) must be below u_max ({self.u_max})", ("u_min", "u_max"))


class PISpeedController:
    """PI speed tracking for the longitudinal point-mass plant."""

    inputs = (
        Signal("v", "m/s", "measured vehicle speed"),
        Signal("v_ref", "m/s", "reference speed"),
        Signal("theta", "rad", "road grade angle (for feed-forward)"),
    )
    outputs = (
        Signal("u", "m/s2", "commanded acceleration"),
        Signal("error", "m/s", "speed error v_ref - v"),
    )

    def __init__(self, config: PISpeedConfig):
        self.config = config
        self.sample_period = config.sample_period
        self.reset()

    def reset(self) -> None:
        self._integral = 0.0

    def step(self, t: float, inputs: Mapping[str, float]) -> dict[str, float]:
        c = self.config
        error = inputs["v_ref"] - inputs["v"]
        feedforward = c.g * math.sin(inputs["theta"]) if c.grade_feedforward else 0.0
        unsaturated = c.kp * error + self._integral + feedforward
        u = min(max(unsaturated, c.u_min), c.u_max)
        if u == unsaturated:  # conditional integration: no wind-up while saturated
            self._integral += c.ki * c.sample_period * error
        return {"u": u, "error": error}
