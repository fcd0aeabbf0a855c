"""Every controller parameter is checked for finiteness and range where it is read (issue 25 item 1).

The ranges are declared on the config fields (:mod:`controllers.ranges`); these tests hold every
built-in controller and every configuration object it builds to them, field by field: NaN is never
taken, an infinite value only where the field says so (``u_min = -inf``: no lower bound), a
401-digit integer is one clear line, and each message names the parameter, the value and the range.
"""

from __future__ import annotations

import dataclasses
import math
import re
import typing

import pytest

import controllers
from controllers.base import ParameterError, make_config
from controllers.lateral.bicycle_model import BicycleParameters
from controllers.lateral.estimator import KalmanCovariances
from controllers.lateral.reference import LaneTransition, Obstacle, Road
from controllers.lateral.stiffness_estimator import EstimatorTuning
from controllers.longitudinal.adaptive_weights import PriorityScores
from controllers.longitudinal.constraints import InputBounds
from controllers.longitudinal.prediction_model import ModelStructure
from controllers.longitudinal.vehicle_model import VehicleParameters
from controllers.qp import QPSettings, ShiftPlan
from controllers.ranges import RANGE, Range, field_ranges, ranged

BUILTIN = ("pi_speed", "longitudinal_mpc", "lateral_mpc", "obstacle_clearance")
SUB_CONFIGS = (InputBounds, VehicleParameters, ModelStructure, PriorityScores, QPSettings, ShiftPlan,
               BicycleParameters, Road, LaneTransition, Obstacle, KalmanCovariances, EstimatorTuning)
HUGE = 10**400


def _config_classes():
    return [controllers.spec(name).config_cls for name in BUILTIN] + list(SUB_CONFIGS)


def _numeric(annotation) -> type | None:
    """float or int when the field holds numbers (``float | None``, ``tuple[float, ...]`` too)."""
    args = typing.get_args(annotation) or (annotation,)
    for arg in args:
        inner = typing.get_args(arg) or (arg,)
        for t in inner:
            if t in (float, int):
                return t
    return None


def _numeric_fields(config_cls):
    hints = typing.get_type_hints(config_cls)
    return [(f, _numeric(hints[f.name])) for f in dataclasses.fields(config_cls)
            if f.init and _numeric(hints[f.name]) is not None]


def _cases():
    for name in BUILTIN:
        for field, kind in _numeric_fields(controllers.spec(name).config_cls):
            yield pytest.param(name, field.name, kind, id=f"{name}.{field.name}")


@pytest.mark.parametrize("config_cls", _config_classes(), ids=lambda c: c.__name__)
def test_every_numeric_field_of_every_controller_config_declares_its_range(config_cls):
    undeclared = [f.name for f, _ in _numeric_fields(config_cls) if RANGE not in f.metadata]
    assert undeclared == []


@pytest.mark.parametrize("config_cls", _config_classes(), ids=lambda c: c.__name__)
def test_every_declared_range_holds_the_fields_default(config_cls):
    for f in dataclasses.fields(config_cls):
        if f.init and f.default is not dataclasses.MISSING and f.default is not None and RANGE in f.metadata:
            values = f.default if isinstance(f.default, tuple) else (f.default,)
            assert all(f.metadata[RANGE].contains(v) for v in values), f.name


def _message_names(message: str, name: str, value: str, allowed: Range) -> bool:
    return f"parameter '{name}'" in message and f"got {value}" in message and (
        str(allowed) in message or any(op in message for op in (">", "<", "a finite number")))


@pytest.mark.parametrize("controller, name, kind", list(_cases()))
def test_nan_infinities_and_a_401_digit_number_are_refused_naming_the_parameter(controller, name, kind):
    config_cls = controllers.spec(controller).config_cls
    allowed = field_ranges(config_cls)[name]
    tuple_field = isinstance(getattr(config_cls(), name), tuple)
    wrap = (lambda v: [v] * len(getattr(config_cls(), name))) if tuple_field else (lambda v: v)
    shown = f"{name}[0]" if tuple_field else name
    if kind is float:
        for value, text in ((math.nan, "nan"), (math.inf, "inf"), (-math.inf, "-inf")):
            if allowed.contains(value):
                continue
            with pytest.raises(ParameterError) as info:
                controllers.create(controller, {name: wrap(value)})
            assert _message_names(str(info.value), shown, text, allowed), str(info.value)
            assert name in info.value.names
            with pytest.raises(ParameterError, match=re.escape(f"'{shown}'")):  # built directly in Python: the same check
                config_cls(**{name: wrap(value)})
        with pytest.raises(ParameterError, match=re.escape(f"parameter '{shown}' = 100000... (401 digits) is too large")):
            controllers.create(controller, {name: wrap(HUGE)})
    else:
        with pytest.raises(ParameterError) as info:
            controllers.create(controller, {name: wrap(HUGE)})
        assert _message_names(str(info.value), shown, r"100000... (401 digits)", allowed), str(info.value)
        assert "an integer in" in str(info.value) or "an integer >=" in str(info.value)


def test_the_issues_case_a_nan_bound_no_longer_disables_the_pi_saturation():
    with pytest.raises(ParameterError, match=r"parameter 'u_max' must be a number in \(-inf, inf\], got nan"):
        controllers.create("pi_speed", {"u_max": math.nan})
    for gain in ("kp", "ki", "g"):
        with pytest.raises(ParameterError, match=f"parameter '{gain}' must be a finite number"):
            controllers.create("pi_speed", {gain: math.nan})
    # An infinite bound is declared (no saturation on that side), and saturates nothing.
    pi = controllers.create("pi_speed", {"u_min": -math.inf, "u_max": math.inf})
    assert pi.step(0.0, {"v": 0.0, "v_ref": 100.0, "theta": 0.0})["u"] == pytest.approx(80.0)


def test_several_values_outside_their_ranges_are_all_named_at_once():
    with pytest.raises(ParameterError) as info:
        controllers.create("longitudinal_mpc", {"ny": 0, "Ks": math.nan, "m": -1.0})
    assert [names for names, _ in info.value.problems] == [("ny",), ("Ks",), ("m",)]
    assert "'Ks' must be a number in [0, 1], got nan" in str(info.value)


def test_contradicting_parameters_are_both_named():
    with pytest.raises(ParameterError) as info:
        controllers.create("pi_speed", {"u_min": 2.0, "u_max": 1.0})
    assert info.value.names == ("u_min", "u_max")
    with pytest.raises(ParameterError) as info:
        controllers.create("longitudinal_mpc", {"u_max": -1.0})  # u_initial = 0 is no longer inside
    assert {"u_initial", "u_max"} <= set(info.value.names)


def test_a_users_config_without_declared_ranges_takes_only_finite_floats():
    @dataclasses.dataclass(frozen=True)
    class Plain:
        gain: float = 1.0
        count: int = 3
        limit: float = ranged(1.0, "[0, inf]")  # declared: +inf allowed

    for value in (math.nan, math.inf, -math.inf):
        with pytest.raises(ParameterError, match="parameter 'gain' must be a finite number, got"):
            make_config(Plain, {"gain": value})
    assert make_config(Plain, {"limit": math.inf}).limit == math.inf
    with pytest.raises(ParameterError, match=r"'limit' must be a number in \[0, inf\], got nan"):
        make_config(Plain, {"limit": math.nan})
    assert make_config(Plain, {"count": HUGE}).count == HUGE  # an int without a range: Python's own


@pytest.mark.parametrize("text, inside, outside", [
    ("[0, 1]", (0, 1, 0.5), (-1e-9, 1.5, math.nan, math.inf)),
    ("(0, 2)", (1e-300, 1.9), (0, 2, math.nan)),
    ("> 0", (1e-300, 1e300), (0, -1, math.inf, math.nan)),
    (">= 0", (0, 5), (-1, math.inf, math.nan)),
    ("[-inf, 0]", (-math.inf, -1, 0), (1e-9, math.inf, math.nan)),
])
def test_ranges_read_the_interval_notation(text, inside, outside):
    r = Range.parse(text)
    assert all(r.contains(x) for x in inside) and not any(r.contains(x) for x in outside)
    with pytest.raises(ValueError, match="cannot read the range"):
        Range.parse("0 .. 1")


def test_numpy_scalars_are_held_to_the_ranges_as_python_numbers():
    """A config built from numpy values (a sweep script's np.linspace): np.float32('nan') is no
    Python float, np.int64(-5) no int, and neither slips past the ranges."""
    import numpy as np

    from controllers.pi_speed import PISpeedConfig

    with pytest.raises(ParameterError, match=r"'u_max' must be a number in \(-inf, inf\], got np.float32\(nan\)"):
        PISpeedConfig(u_max=np.float32("nan"))
    with pytest.raises(ParameterError, match=r"'kp' must be an integer >= 0, got np.int64\(-5\)"):
        PISpeedConfig(kp=np.int64(-5))
    assert PISpeedConfig(kp=np.float64(0.5)).kp == 0.5
