"""Controllers by registered name, as a run file refers to them (``controller: pi_speed``)."""

from __future__ import annotations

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


_REGISTRY: dict[str, ControllerSpec] = {}


def register(name: str, config_cls: type, description: str):
    """Class/function decorator: register ``factory(config) -> Controller`` under ``name``."""

    def decorate(factory):
        if name in _REGISTRY:
            raise ValueError(f"controller '{name}' is already registered")
        _REGISTRY[name] = ControllerSpec(name, config_cls, factory, description)
        return factory

    return decorate


def _load_builtin() -> None:
    # Importing the modules runs their @register decorators.
    from controllers import pi_speed  # noqa: F401
    for module in ("longitudinal_mpc", "lateral_mpc"):
        try:
            __import__(f"{__package__}.{module}")
        except ModuleNotFoundError as exc:
            if exc.name != f"{__package__}.{module}":
                raise


def names() -> list[str]:
    """Names of all registered controllers, sorted."""
    _load_builtin()
    return sorted(_REGISTRY)


def spec(name: str) -> ControllerSpec:
    """The spec registered under ``name``; KeyError with a did-you-mean when unknown."""
    _load_builtin()
    try:
        return _REGISTRY[name]
    except KeyError:
        hint = did_you_mean(name, list(_REGISTRY))
        raise KeyError(f"no controller named '{name}'{hint}; registered: {', '.join(sorted(_REGISTRY))}") from None


def create(name: str, parameters: Mapping[str, Any] | None = None) -> Controller:
    """Build the controller registered as ``name`` with ``parameters`` (checked by make_config)."""
    s = spec(name)
    return s.factory(make_config(s.config_cls, parameters or {}))
