"""The cornering-stiffness estimator (RLS) in open loop on the linear bicycle FMU: it converges to
the plant's true stiffness under a stated excitation and stays put without one."""

from __future__ import annotations

import math

import numpy as np
import pytest
from fmu_driver import Plant

from controllers.lateral.bicycle_model import PARAMETER_SETS
from controllers.lateral.stiffness_estimator import EstimatorTuning, StiffnessEstimator

TS = 0.1  # the lateral MPC's sample period [s]


def _drive(fmu, car: str, vx: float, Cf: float, Cr: float, steering, seconds: float, delay_steps: int = 0,
           tuning: EstimatorTuning | None = None):
    """Step the FMU in 10 ms steps with the steering held over each 0.1 s sample (as the MPC
    applies it), reaching the wheels ``delay_steps`` x 10 ms late; the estimator sees the FMU's
    ydot and psidot at every sample and the commanded steering."""
    p = PARAMETER_SETS[car]
    estimator = StiffnessEstimator(p.m, p.Iz, p.lf, p.lr, p.Cf, p.Cr, TS, tuning)
    with Plant(fmu) as plant:
        plant.initialize(m=p.m, Iz=p.Iz, lf=p.lf, lr=p.lr, Cf=Cf, Cr=Cr, vx=vx)
        t, delta = 0.0, 0.0
        estimator.update(*plant.get("ydot", "psidot"), delta, vx)
        for k in range(int(round(seconds / TS))):
            previous, delta = delta, steering(k * TS)
            for j in range(10):
                plant.set(delta=previous if j < delay_steps else delta)
                plant.do_step(t, 0.01)
                t = round(t + 0.01, 9)
            estimator.update(*plant.get("ydot", "psidot"), delta, vx)
    return estimator


def _weave(amplitude: float, period: float):
    """The stated excitation: a sine of the steering with its second harmonic."""
    return lambda t: amplitude * (math.sin(2 * math.pi * t / period) + 0.5 * math.sin(4 * math.pi * t / period))


@pytest.mark.parametrize("car,vx", [("passenger_car", 10.0), ("passenger_car", 20.0), ("small_car", 3.0)])
@pytest.mark.parametrize("front,rear", [(1.3, 0.7), (0.7, 1.3), (1.3, 1.3), (0.7, 0.7)])
def test_converges_to_the_true_stiffness_within_5_percent(built_fmus, car, vx, front, rear):
    p = PARAMETER_SETS[car]
    amplitude = 0.02 if car == "passenger_car" else 0.05  # rad: about 1 and 3 degrees of steering
    estimator = _drive(built_fmus["BicycleLateral"], car, vx, front * p.Cf, rear * p.Cr, _weave(amplitude, 2.0), 10.0)
    Cf, Cr = estimator.stiffness
    assert Cf == pytest.approx(front * p.Cf, rel=0.05) and Cr == pytest.approx(rear * p.Cr, rel=0.05)
    assert estimator.trusted and estimator.updates >= 50


@pytest.mark.parametrize("car,vx", [("passenger_car", 10.0), ("small_car", 3.0)])
def test_an_actuator_delay_is_estimated_and_does_not_bias_the_stiffness(built_fmus, car, vx):
    """The steering reaches the wheels 20 ms after the command: the estimator finds the delay and
    the stiffness; with delay_max = 0 (no delay in its model) the same data bias the stiffness."""
    p = PARAMETER_SETS[car]
    amplitude = 0.02 if car == "passenger_car" else 0.05
    drive = (built_fmus["BicycleLateral"], car, vx, 1.3 * p.Cf, 0.7 * p.Cr, _weave(amplitude, 2.0), 10.0)
    estimator = _drive(*drive, delay_steps=2)
    Cf, Cr = estimator.stiffness
    assert Cf == pytest.approx(1.3 * p.Cf, rel=0.05) and Cr == pytest.approx(0.7 * p.Cr, rel=0.05)
    assert estimator.delay == pytest.approx(0.02, abs=0.004)
    blind = _drive(*drive, delay_steps=2, tuning=EstimatorTuning(delay_max=0.0)).stiffness
    assert max(abs(blind[0] / (1.3 * p.Cf) - 1), abs(blind[1] / (0.7 * p.Cr) - 1)) > 0.05


def test_stays_put_without_excitation(built_fmus):
    p = PARAMETER_SETS["passenger_car"]
    estimator = _drive(built_fmus["BicycleLateral"], "passenger_car", 15.0, 1.3 * p.Cf, 0.7 * p.Cr,
                       lambda t: 0.0, 30.0)  # straight driving: no slip, nothing to learn from
    assert estimator.updates == 0 and not estimator.trusted
    assert estimator.stiffness == (p.Cf, p.Cr)
    t = EstimatorTuning()
    assert np.array_equal(estimator.P, np.diag([t.initial_std ** 2] * 2 + [(t.delay_initial_std / TS) ** 2]))
    assert estimator.delay == 0.0  # no covariance wind-up, no drift of the delay either


def test_no_covariance_wind_up_in_a_long_steady_turn(built_fmus):
    """Constant steering excites the stiffness but not the delay (delta_{k-2} = delta_{k-1}): the
    forgetting factor must not blow up the delay's variance over 300 s of it."""
    p = PARAMETER_SETS["passenger_car"]
    estimator = _drive(built_fmus["BicycleLateral"], "passenger_car", 15.0, 1.3 * p.Cf, 0.7 * p.Cr,
                       lambda t: 0.02, 300.0)
    t = EstimatorTuning()
    assert estimator.updates > 2900
    assert estimator.P[2, 2] <= (t.delay_initial_std / TS) ** 2 * (1 + 1e-12)
    assert np.all(np.linalg.eigvalsh(estimator.P) >= -1e-15)  # still a covariance
    Cf, Cr = estimator.stiffness  # a steady turn tells the understeer, not both stiffnesses: bounded
    assert 0.5 * p.Cf <= Cf <= 2 * p.Cf and 0.5 * p.Cr <= Cr <= 2 * p.Cr


def test_bounds_hold_on_nonsense_data():
    p = PARAMETER_SETS["passenger_car"]
    estimator = StiffnessEstimator(p.m, p.Iz, p.lf, p.lr, p.Cf, p.Cr, TS)
    rng = np.random.default_rng(1)
    for _ in range(200):
        estimator.update(*rng.normal(0, 1, 2), float(rng.normal(0, 0.1)), 10.0)
    Cf, Cr = estimator.stiffness
    assert 0.5 * p.Cf <= Cf <= 2 * p.Cf and 0.5 * p.Cr <= Cr <= 2 * p.Cr
    with pytest.raises(ValueError, match="forgetting"):
        EstimatorTuning(forgetting=1.5)


def test_the_closed_form_zero_order_hold_equals_the_matrix_exponential():
    from scipy.linalg import expm

    from controllers.lateral.stiffness_estimator import zoh_2x2

    rng = np.random.default_rng(0)
    cases = [rng.normal(0, 5, 6) for _ in range(500)]
    cases += [np.array(c, dtype=float) for c in ([-2, 0, 0, -2, 1, 1], [-2, 1e-12, 0, -2, 1, 1], [0, 1, 0, 0, 1, 0.5],
                                                  [0, 0, 0, 0, 1, 2], [-6.6, -6.19, 2.09, -7.78, 24, 15])]
    for a11, a12, a21, a22, b1, b2 in cases:  # real, complex and double eigenvalues, a singular A
        M = np.zeros((3, 3))
        M[:2, :2] = [[a11, a12], [a21, a22]]
        M[:2, 2] = [b1, b2]
        E = expm(M * TS)
        Ad, bd = zoh_2x2(a11, a12, a21, a22, b1, b2, TS)
        np.testing.assert_allclose(np.reshape(Ad, (2, 2)), E[:2, :2], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(bd, E[:2, 2], rtol=1e-12, atol=1e-12)
