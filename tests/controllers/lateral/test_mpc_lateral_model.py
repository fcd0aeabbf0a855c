"""Lateral bicycle model (paper 2, corrected): matrices, parameter sets, ZOH vs Euler, the cache."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml
from project import ROOT
from scipy.linalg import expm

from controllers.base import ParameterError
from controllers.lateral.bicycle_model import (
    PARAMETER_SETS,
    BicycleParameters,
    DiscreteModelCache,
    continuous_matrices,
    discretise,
    parameter_set,
    road_frame_matrices,
)

SMALL, CAR = PARAMETER_SETS["small_car"], PARAMETER_SETS["passenger_car"]
CASES = [(SMALL, 1.0), (SMALL, 3.0), (CAR, 10.0), (CAR, 20.0)]


def paper_printed_A(p: BicycleParameters, vx: float) -> np.ndarray:
    """Eq 11 as printed: first row [1 0 0 0] and a minus in the yaw damping."""
    A, _ = continuous_matrices(p, vx)
    A[0] = [1.0, 0.0, 0.0, 0.0]
    A[3, 3] = -2 * (p.Cf * p.lf**2 - p.Cr * p.lr**2) / (p.Iz * vx)
    return A


@pytest.mark.parametrize("p, vx", CASES)
def test_continuous_matrices_are_the_corrected_model(p, vx):
    A, B = continuous_matrices(p, vx)
    cf, cr = 2 * p.Cf, 2 * p.Cr
    np.testing.assert_array_equal(A[0], [0.0, 1.0, 0.0, 0.0])
    np.testing.assert_array_equal(A[2], [0.0, 0.0, 0.0, 1.0])
    assert A[1, 1] == pytest.approx(-(cf + cr) / (p.m * vx))
    assert A[1, 3] == pytest.approx(-vx - (cf * p.lf - cr * p.lr) / (p.m * vx))
    assert A[3, 1] == pytest.approx(-(cf * p.lf - cr * p.lr) / (p.Iz * vx))
    assert A[3, 3] == pytest.approx(-(cf * p.lf**2 + cr * p.lr**2) / (p.Iz * vx))
    np.testing.assert_allclose(B[:, 0], [0.0, cf / p.m, 0.0, cf * p.lf / p.Iz])
    eig = np.linalg.eigvals(A)
    assert np.all(eig.real <= 1e-9)  # no unstable pole
    assert np.min(np.abs(eig - 1.0)) > 0.5  # in particular none at +1
    assert np.sum(np.abs(eig) < 1e-9) == 2  # the two integrators y and psi
    # the printed eq 11 has a pole at exactly +1 (its first row); with the minus in the yaw
    # damping it has a second unstable pole at 1, 3 and 10 m/s (not at 20 m/s)
    printed = np.linalg.eigvals(paper_printed_A(p, vx))
    assert np.min(np.abs(printed - 1.0)) < 1e-9
    assert (np.sum(printed.real > 1e-9) == 2) == (vx < 20)


def test_road_frame_model_replaces_y_by_the_lateral_position():
    A, B = road_frame_matrices(SMALL, 3.0)
    A0, B0 = continuous_matrices(SMALL, 3.0)
    np.testing.assert_array_equal(A[0], [0.0, 1.0, 3.0, 0.0])  # Y' = ydot + vx psi
    np.testing.assert_array_equal(A[1:], A0[1:])
    np.testing.assert_array_equal(B, B0)


@pytest.mark.parametrize("p, vx", CASES)
def test_zoh_equals_the_matrix_exponential(p, vx):
    A, B = road_frame_matrices(p, vx)
    Ad, Bd = discretise(A, B, 0.1)
    M = np.zeros((5, 5))
    M[:4, :4], M[:4, 4:] = A, B
    E = expm(M * 0.1)  # exact ZOH: [[Ad, Bd], [0, 1]] = exp([[A, B], [0, 0]] Ts)
    np.testing.assert_allclose(Ad, E[:4, :4], rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(Bd, E[:4, 4:], rtol=1e-10, atol=1e-12)
    cached = DiscreteModelCache(p, 0.1)(vx)
    np.testing.assert_array_equal(cached.Ad, Ad)
    np.testing.assert_array_equal(cached.Bd, Bd)


@pytest.mark.parametrize("vx", [1.0, 3.0])
def test_forward_euler_is_unstable_for_the_small_car_and_zoh_is_not(vx):
    A, B = continuous_matrices(SMALL, vx)
    fast = np.linalg.eigvals(A).real.min()
    assert abs(fast) * 0.1 > 2  # |1 + lambda Ts| > 1
    euler, _ = discretise(A, B, 0.1, method="euler")
    zoh, _ = discretise(A, B, 0.1)
    assert np.abs(np.linalg.eigvals(euler)).max() > 2.0
    radius = np.sort(np.abs(np.linalg.eigvals(zoh)))
    np.testing.assert_allclose(radius[-2:], 1.0, atol=1e-9)  # the integrators
    assert radius[:2].max() < 0.2  # exp(lambda Ts) of the fast lateral modes


def test_parameter_sets_and_per_tyre_stiffness():
    assert (CAR.m, CAR.Iz, CAR.lf, CAR.lr, CAR.Cf, CAR.Cr) == (1575.0, 2875.0, 1.2, 1.6, 19000.0, 33000.0)
    assert (SMALL.m, SMALL.Iz, SMALL.lf, SMALL.lr) == (3.74, 0.04712, 0.15875, 0.17145)
    assert (2 * SMALL.Cf, 2 * SMALL.Cr) == (94.0, 101.0)  # the axle values of the F1TENTH-like set
    assert parameter_set("small_car") is SMALL
    with pytest.raises(ParameterError, match="unknown parameter set 'tiny'.*passenger_car"):
        parameter_set("tiny")
    with pytest.raises(ParameterError, match="'Cf' must be a finite number > 0"):
        BicycleParameters(1.0, 1.0, 1.0, 1.0, -1.0, 1.0, 1.0, 1.0)
    # understeer gradient of the passenger car as documented for the FMU (docs/fmus.md)
    assert CAR.understeer_gradient == pytest.approx(0.01346, abs=5e-6)


def test_the_fmu_defaults_are_the_passenger_car_with_per_tyre_stiffness():
    spec = yaml.safe_load((ROOT / "fmus" / "BicycleLateral" / "model.yaml").read_text())
    start = {v["name"]: v.get("start") for v in spec["variables"]}
    assert {k: float(start[k]) for k in ("m", "Iz", "lf", "lr", "Cf", "Cr")} == {
        "m": CAR.m, "Iz": CAR.Iz, "lf": CAR.lf, "lr": CAR.lr, "Cf": CAR.Cf, "Cr": CAR.Cr}
    source = (ROOT / "fmus" / "BicycleLateral" / "model.c").read_text()
    assert "2.0 * mv->Cf" in source and "2.0 * mv->Cr" in source  # the FMU doubles them too


def test_cache_rediscretises_when_the_speed_changes():
    cache = DiscreteModelCache(SMALL, 0.1, resolution=0.01, vx_min=0.1, max_entries=3)
    a = cache(1.0)
    assert cache(1.0) is a and cache(1.004) is a  # same rounded speed
    assert cache.misses == 1
    b = cache(3.0)
    assert b is not a and b.vx == 3.0 and cache.misses == 2
    assert not np.allclose(a.Ad, b.Ad)
    assert cache(0.01).vx == 0.1  # raised to vx_min
    cache(5.0)  # 4 entries > 3: the least recently used (1.0) is dropped
    assert cache(1.0) is not a
    with pytest.raises(ValueError, match="finite"):
        cache(math.nan)
    with pytest.raises(ValueError, match="vx must be a finite speed > 0"):
        continuous_matrices(SMALL, 0.0)
