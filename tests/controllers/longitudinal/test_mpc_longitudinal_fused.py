"""The fused per-step path of the longitudinal MPC equals the reference path bit for bit.

``LongitudinalMPC`` builds the QP of the default configuration (first-order model, corrected cost,
re-linearised every step) with ``_FusedFirstOrderQP`` and sends it with ``QPSolver.update_values``;
``fused=False`` forces the reference path (``VehiclePredictor`` + ``CostBuilder`` + ``update``).
Both must give identical outputs (``==``, not approximately), because they do the same
floating-point operations element by element.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

import controllers
from controllers.base import ParameterError
from controllers.longitudinal.adaptive_weights import AdaptiveWeights, grade_table, slip_table
from controllers.longitudinal.constraints import InputBounds, InputConstraints
from controllers.longitudinal.cost import CostBuilder
from controllers.longitudinal.mpc import LongitudinalMPC, LongitudinalMPCConfig
from controllers.qp import QPSettings, QPSolver

EXACT = [k for k in LongitudinalMPC.outputs if k.name != "solve_time"]  # solve_time is a clock


def random_inputs(seed: int, steps: int):
    """A random but plausible input sequence, with a few edge points (v = 0, theta = +-90 deg)."""
    rng = np.random.default_rng(seed)
    v, out = 15.0, []
    for k in range(steps):
        v = min(max(v + rng.normal(0.0, 0.4), 0.0), 40.0)
        theta = math.radians(rng.choice([rng.uniform(-20, 20), 10.0, -10.0, 0.0]))
        s = float(rng.choice([rng.uniform(-1, 1), 0.0, 0.2, 0.8, 1.0]))
        out.append({"v": v, "v_ref": float(rng.choice([0.0, 15.0, 20.0, 30.0])), "theta": theta, "s": s})
    out[steps // 2] = {"v": 0.0, "v_ref": 5.0, "theta": math.pi / 2, "s": 0.0}  # a ~ 0: bd = Ts branch
    out[steps // 2 + 1] = {"v": 0.0, "v_ref": 5.0, "theta": -math.pi / 2, "s": 1.0}
    return out


def run_both(parameters: dict, inputs):
    config = LongitudinalMPCConfig(**parameters)
    fused, reference = LongitudinalMPC(config), LongitudinalMPC(config, fused=False)
    assert fused._fused is not None and reference._fused is None
    for k, inp in enumerate(inputs):
        a, b = fused.step(0.1 * k, inp), reference.step(0.1 * k, inp)
        assert [a[s.name] for s in EXACT] == [b[s.name] for s in EXACT], f"step {k}: {a} != {b}"
        ra, rb = fused.last_result, reference.last_result
        assert np.array_equal(ra.x, rb.x) and (ra.status, ra.iterations) == (rb.status, rb.iterations)
    return fused, reference


@pytest.mark.parametrize("parameters", [
    {},
    {"weights": "fixed", "W": (0.4, 0.2, 0.1, 0.3)},
    {"weights": "fixed", "W": (1.0, 0.0, 0.0, 0.0)},
    {"ny": 10, "nu": 3, "Ks": 0.2},
    {"ny": 50, "nu": 10, "sample_period": 0.05},
    {"ny": 7, "nu": 1},
    {"warm_start": False},
    {"warm_start_shift": False, "u_initial": 1.0},
    {"u_min": -2.0, "u_max": 1.0, "du_min": -0.1, "du_max": 0.05, "m": 900.0, "v_eps": 0.5},
])
@pytest.mark.parametrize("seed", [0, 1])
def test_fused_step_equals_the_reference_step_bit_for_bit(parameters, seed):
    fused, reference = run_both(parameters, random_inputs(seed, 150))
    fused.reset()
    reference.reset()
    run_both(parameters, random_inputs(seed + 10, 30))  # and again after a reset


def test_fused_qp_data_equal_the_reference_cost_and_bounds():
    mpc = controllers.create("longitudinal_mpc", {"weights": "fixed", "W": (0.3, 0.3, 0.2, 0.2)})
    c, fq = mpc.config, mpc._fused
    rng = np.random.default_rng(3)
    for _ in range(50):
        v, v_prev, v_ref = rng.uniform(0, 40, size=3)
        theta, s, u_prev = rng.uniform(-0.3, 0.3), rng.uniform(-1, 1), rng.uniform(-4, 3)
        fq.set_weights(c.W)
        G = fq.build(v, v_prev, v_ref, theta, s, u_prev)
        H, phi = mpc._predictor.predict(v, u_prev, theta, s, np.array([v, v_prev]), np.zeros(0))
        cost = CostBuilder(c.ny, c.nu).corrected(H, phi, np.full(c.ny, v_ref), v, u_prev, c.W)
        nu = c.nu
        assert np.array_equal(G[:nu, :nu], cost.S) and np.array_equal(fq.q, cost.f) and G[nu, nu] == cost.c
        assert np.array_equal(fq.Px, mpc._qp._P.values(2.0 * cost.S))
        l, u = mpc._constraints.bounds(u_prev)
        assert np.array_equal(fq.l, l) and np.array_equal(fq.u, u)


def test_fused_step_falls_back_like_the_reference_step():
    parameters = {"weights": "fixed", "W": (0.5, 0.2, 0.0, 0.3)}
    config = LongitudinalMPCConfig(**parameters)
    fused, reference = LongitudinalMPC(config), LongitudinalMPC(config, fused=False)
    inp = {"v": 18.0, "v_ref": 20.0, "theta": 0.0, "s": 0.3}
    for mpc in (fused, reference):
        mpc.step(0.0, inp)
        mpc._qp.set_settings(QPSettings(max_iter=1))  # "maximum iterations reached"
    a = fused.step(0.1, dict(inp, v=18.05, v_ref=25.0))
    b = reference.step(0.1, dict(inp, v=18.05, v_ref=25.0))
    assert a["fallback"] == 1.0 and [a[s.name] for s in EXACT] == [b[s.name] for s in EXACT]
    assert fused.last_result.fallback and np.array_equal(fused.last_result.x, reference.last_result.x)


def test_fused_step_rejects_non_finite_qp_data_like_the_reference_step():
    for fused in (None, False):
        mpc = LongitudinalMPC(LongitudinalMPCConfig(weights="fixed"), fused=fused)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # the overflows themselves
            mpc.step(0.0, {"v": -1e308, "v_ref": 0.0, "theta": 0.0, "s": 0.0})  # finite P, q: solved
            with pytest.raises(ValueError, match="q must be finite"):
                mpc.step(0.1, {"v": 1e308, "v_ref": 0.0, "theta": 0.0, "s": 0.0})


@pytest.mark.parametrize("parameters", [{"cost_form": "paper"}, {"linearisation": "fixed"},
                                        {"actuator_time_constant": 0.2}, {"input_delay_steps": 1},
                                        {"u_min": -math.inf}])
def test_other_configurations_take_the_reference_path(parameters):
    assert controllers.create("longitudinal_mpc", parameters)._fused is None
    with pytest.raises(ParameterError, match="fused step needs"):
        LongitudinalMPC(LongitudinalMPCConfig(**parameters), fused=True)


@pytest.mark.parametrize("direct_binding", [True, False])
def test_update_values_equals_the_checked_update(direct_binding):
    ny, nu = 20, 5
    h = 0.1 * np.cumsum(0.95 ** np.arange(ny))
    H = np.array([[h[j - c] if j >= c else 0.0 for c in range(nu)] for j in range(ny)])
    con = InputConstraints(InputBounds(), nu)
    builder = CostBuilder(ny, nu)
    solvers = [QPSolver(np.eye(nu), np.zeros(nu), con.A, *con.bounds(0.0), direct_binding=direct_binding)
               for _ in range(2)]
    rng = np.random.default_rng(0)
    for _ in range(10):
        u_prev = rng.uniform(-3, 2)
        cost = builder.corrected(H * rng.uniform(0.5, 2), 15 + rng.normal(size=ny), np.full(ny, 17.0), 15.0,
                                 u_prev, (0.4, 0.1, 0.1, 0.4))
        l, u = con.bounds(u_prev)
        solvers[0].update(q=cost.f, l=l, u=u, P=2 * cost.S)
        P = 2 * cost.S
        solvers[1].update_values(cost.f.copy(), l.copy(), u.copy(), P[solvers[1].P_rows, solvers[1].P_cols])
        a, b = (qp.solve_fields() for qp in solvers)
        assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
        assert a[2:5] == b[2:5] and a[6:] == b[6:]  # a[5] is the solve time


def test_adaptive_weights_with_remembered_rows_equal_the_table_look_up():
    aw = AdaptiveWeights(grade_table(), slip_table())
    rng = np.random.default_rng(1)
    limits_theta = [math.radians(d) for d in (-90, -10, 10, 90)]
    for _ in range(2000):
        theta = float(rng.choice([rng.uniform(-math.pi / 2, math.pi / 2), *limits_theta]))
        s = float(rng.choice([rng.uniform(-1, 1), -1.0, 0.0, 0.2, 0.5, 0.8, 1.0, np.nextafter(0.2, 0)]))
        expected = aw._combined[aw.grade.row_index(theta)][aw.slip.row_index(s)]
        assert aw.weights(theta, s) == expected
