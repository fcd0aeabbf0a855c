"""Controllers by registered name, as a run file refers to them (``controller: pi_speed``).

The built-in controllers are listed in :data:`BUILTIN` by module and class name and imported
only when a run asks for one, so a run of the PI demo never imports the MPCs (and their solver
stack). :func:`register` adds a user's controller under a new name.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from controllers.base import Controller, did_you_mean, make_config


@dataclass(frozen=True)
class ControllerSpec:
    """How to build one registered controller: its config dataclass and a factory taking it."""

    name: str
    config_cls: type
    factory: Callable[[Any], Controller]
    description: str


@dataclass(frozen=True)
class BuiltinController:
    """A built-in controller: where its class and config dataclass live, imported on first use."""

    name: str
    module: str
    factory: str  # class (or function) taking the config
    config: str  # config dataclass
    description: str


BUILTIN: tuple[BuiltinController, ...] = (
    BuiltinController("pi_speed", "controllers.pi_speed", "PISpeedController", "PISpeedConfig",
                      "PI speed controller with anti-windup and grade feed-forward"),
    BuiltinController("longitudinal_mpc", "controllers.longitudinal.mpc", "LongitudinalMPC",
                      "LongitudinalMPCConfig",
                      "road-condition-adaptive longitudinal MPC (paper 1): CARIMA prediction, QP solved by OSQP"),
    BuiltinController("lateral_mpc", "controllers.lateral.mpc", "LateralMPC", "LateralMPCConfig",
                      "lateral lane-change / obstacle-avoidance MPC (paper 2): ZOH bicycle model, offset-free "
                      "Kalman estimator, soft lane and obstacle constraints, QP solved by OSQP"),
    BuiltinController("obstacle_clearance", "controllers.lateral.clearance_monitor", "ClearanceMonitor",
                      "ClearanceMonitorConfig",
                      "body-obstacle clearance of the plant's pose at every sample (a monitor, not a controller)"),
)
_BUILTIN = {b.name: b for b in BUILTIN}
_REGISTRY: dict[str, ControllerSpec] = {}


def register(name: str, config_cls: type, description: str):
    """Class/function decorator: register ``factory(config) -> Controller`` under ``name``."""

    def decorate(factory):
        if name in _REGISTRY or name in _BUILTIN:
            raise ValueError(f"controller '{name}' is already registered")
        _REGISTRY[name] = ControllerSpec(name, config_cls, factory, description)
        return factory

    return decorate


def names() -> list[str]:
    """Names of all registered controllers (built-in and user-registered), sorted; imports none."""
    return sorted({*_BUILTIN, *_REGISTRY})


def describe(name: str) -> str:
    """The one-line description of the controller ``name``, without importing it."""
    if name in _BUILTIN:
        return _BUILTIN[name].description
    return spec(name).description


def _load_builtin(builtin: BuiltinController) -> ControllerSpec:
    module = importlib.import_module(builtin.module)
    loaded = ControllerSpec(builtin.name, getattr(module, builtin.config), getattr(module, builtin.factory),
                            builtin.description)
    _REGISTRY[builtin.name] = loaded
    return loaded


def spec(name: str) -> ControllerSpec:
    """The spec registered under ``name`` (a built-in is imported now); KeyError with a
    did-you-mean when unknown."""
    if name in _REGISTRY:
        return _REGISTRY[name]
    if name in _BUILTIN:
        return _load_builtin(_BUILTIN[name])
    hint = did_you_mean(name, names())
    raise KeyError(f"no controller named '{name}'{hint}; registered: {', '.join(names())}") from None


def create(name: str, parameters: Mapping[str, Any] | None = None) -> Controller:
    """Build the controller registered as ``name`` with ``parameters`` (checked by make_config)."""
    s = spec(name)
    return s.factory(make_config(s.config_cls, parameters or {}))
