"""Stiffness adaptation of the lateral MPC: which cornering stiffness the prediction model uses.

With ``adaptation: stiffness`` the controller feeds every sample to a
:class:`~controllers.lateral.stiffness_estimator.StiffnessEstimator` and, once the estimate is
trusted, predicts with the estimated ``(Cf, Cr)`` instead of the nominal ones. The estimate is
quantised to steps of ``resolution`` (relative to the nominal value: ratios ``1 + j resolution``),
and the model, its Kalman gain and the condensed prediction are rebuilt only when the estimate
moves more than ``1.5 resolution`` away from the model's value (a dead band: an estimate that
still converges, or wanders by a step, does not rebuild the model every sample; each rebuild
costs about 1.5-3 ms, 10-20 fixed steps), as the speed schedule (``vx_resolution``) rebuilds
them when the speed moves; a model seen before is reused from the controller's cache.

:attr:`StiffnessAdaptation.key` is that quantised ratio pair: ``(1.0, 1.0)`` (the nominal model)
until the estimator is trusted, and with ``adaptation: none`` always.
"""

from __future__ import annotations

import dataclasses

from controllers.lateral.bicycle_model import BicycleParameters
from controllers.lateral.stiffness_estimator import EstimatorTuning, StiffnessEstimator

NOMINAL = (1.0, 1.0)
HYSTERESIS = 1.5  # steps of resolution: the dead band around the model's stiffness


class StiffnessAdaptation:
    """The estimator and the quantised stiffness ratios the prediction model uses.

    ``vehicle``: the nominal vehicle (the controller's model parameters); ``Ts`` [s]: the sample
    period; ``resolution``: the relative quantisation step of the model's stiffness (> 0).
    """

    def __init__(self, vehicle: BicycleParameters, Ts: float, tuning: EstimatorTuning, resolution: float):
        if not resolution > 0:
            raise ValueError(f"stiffness_resolution must be > 0, got {resolution}")
        self.vehicle_nominal = vehicle
        self.resolution = resolution
        self.estimator = StiffnessEstimator(vehicle.m, vehicle.Iz, vehicle.lf, vehicle.lr, vehicle.Cf, vehicle.Cr,
                                            Ts, tuning)
        self.key = NOMINAL
        self.adopted = False  # True once the model uses the estimate

    def reset(self) -> None:
        self.estimator.reset()
        self.key = NOMINAL
        self.adopted = False

    def update(self, ydot: float, psidot: float, delta: float, vx: float) -> tuple[float, float]:
        """Take the sample at ``t_k`` (``delta`` [rad]: the steering held over ``[t_{k-1}, t_k)``);
        returns the key of the model to predict with."""
        e = self.estimator
        if e.update(ydot, psidot, delta, vx) and e.trusted:
            q = self.resolution
            ratios = e.ratios
            if not self.adopted or any(abs(x - k) > HYSTERESIS * q for x, k in zip(ratios, self.key)):
                self.key = tuple(round(round(x / q) * q, 12) for x in ratios)
                self.adopted = True
        return self.key

    def vehicle(self, key: tuple[float, float]) -> BicycleParameters:
        """The nominal vehicle with its stiffness scaled by the ratios ``key``."""
        if key == NOMINAL:
            return self.vehicle_nominal
        v = self.vehicle_nominal
        return dataclasses.replace(v, Cf=v.Cf * key[0], Cr=v.Cr * key[1])
