"""The body-obstacle clearance at every plant sample, as a participant (``obstacle_clearance``).

The lateral MPC reports the clearance only at its own samples (every ``Ts`` = 0.1 s); a suite
that must show the car never touches the obstacle needs it at every communication step. This
participant samples the plant's pose ``(X, Y, psi)`` at its ``sample_period`` (set it to the run's
step) and outputs the signed distance [m] between the car's rotated body and the obstacle
rectangle (:func:`controllers.lateral.reference.rectangle_clearance`: negative is the penetration
depth), and its smallest value so far (both ``1e6`` before the first sample, as the MPC's). Its obstacle is given directly (``obstacle_X``,
``obstacle_Y``, size) and not taken from the controller, so a run checks the controller against
the world, not against the controller's own belief about it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from controllers.base import Signal, check_ranges
from controllers.lateral.reference import NO_OBSTACLE_CLEARANCE, Obstacle, rectangle_clearance
from controllers.ranges import ranged


@dataclass(frozen=True)
class ClearanceMonitorConfig:
    """The obstacle and the car's body [m]; ``sample_period`` [s]."""

    sample_period: float = ranged(0.01, "> 0")
    obstacle_X: float = ranged(50.0)
    obstacle_Y: float = ranged(0.0)
    obstacle_length: float = ranged(5.0, "> 0")
    obstacle_width: float = ranged(2.0, "> 0")
    car_length: float = ranged(5.0, "> 0")
    car_width: float = ranged(2.0, "> 0")

    def __post_init__(self):
        check_ranges(self)


class ClearanceMonitor:
    """Signed body-obstacle distance of a car at ``(X, Y, psi)``."""

    inputs = (
        Signal("X", "m", "global X position of the centre of gravity"),
        Signal("Y", "m", "global Y position of the centre of gravity"),
        Signal("psi", "rad", "yaw angle"),
    )
    outputs = (
        Signal("clearance", "m", "signed distance body-obstacle (negative: penetration depth)",
               start=NO_OBSTACLE_CLEARANCE),
        Signal("clearance_min", "m", "smallest clearance since reset", start=NO_OBSTACLE_CLEARANCE),
    )

    def __init__(self, config: ClearanceMonitorConfig):
        c = config
        self.config = c
        self.sample_period = c.sample_period
        # the safe zone and the detection distance do not enter the distance; any valid values
        self._obstacle = Obstacle(c.obstacle_X, c.obstacle_Y, c.obstacle_length, c.obstacle_width, 1.0, 1.0, 0.0)
        self.reset()

    def reset(self) -> None:
        self._min = math.inf

    def step(self, t: float, inputs: Mapping[str, float]) -> dict[str, float]:
        X, Y, psi = (float(inputs[k]) for k in ("X", "Y", "psi"))
        if not all(map(math.isfinite, (X, Y, psi))):
            raise ValueError(f"the pose must be finite, got X={X}, Y={Y}, psi={psi}")
        c = self.config
        clearance = rectangle_clearance(X, Y, psi, c.car_length, c.car_width, self._obstacle)
        self._min = min(self._min, clearance)
        return {"clearance": clearance, "clearance_min": self._min}
