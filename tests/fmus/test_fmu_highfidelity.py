"""The higher-fidelity twins VehicleLongitudinalWheel and BicycleNonlinear on the built FMUs.

References are written here from the equations in docs/fmus.md (not from model.c; the wheel is
written with omega as the state where the FMU uses R omega) and integrated with scipy's solve_ivp
(DOP853, rtol = atol = 1e-12) with the inputs held as in tests/test_fmu_simulation.py: CS with
smooth inputs sampled on the 10 ms grid, ME with inputs that change in steps at input events.

Besides the reference runs: FMI 2.0 / 3.0 agreement, the physics each twin adds (lag, slip,
friction limit, locked wheel, lateral saturation), the reduction of BicycleNonlinear to
BicycleLateral for small steering, parameter validation, the runtime checks, and that each twin
offers the interface of its simple plant's role (the one-line swap in a run file).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu
from fmu_driver import Plant
from plant_reference import (
    LAT,
    NONLINEAR,
    SMALL_CAR,
    WHEEL,
    H,
    burckhardt,
    held_input_reference,
    held_values,
    nonlinear_forces,
    nonlinear_rhs,
    resistance,
    signals,
    simulate,
    step_signals,
    step_values,
    wheel_outputs,
    wheel_rhs,
)
from scipy.integrate import solve_ivp

from cosim.master.roles import ROLES, interface_problems
from cosim.participants.fmu_archive import read_fmu_info

SUFFIXES = ["", "-fmi3"]

# ---- independent references ---------------------------------------------------------------------

def _max_error(result, reference, names):
    return {name: float(np.max(np.abs(result[name][1:] - reference[:, i]))) for i, name in enumerate(names)}


def _check(errors, tolerances):
    for name, error in errors.items():
        assert error < tolerances[name], f"{name}: max error {error:.3g} >= {tolerances[name]:.3g}"


# ---- VehicleLongitudinalWheel against the reference ----------------------------------------------

# Stated tolerances (maximum absolute error over the run). CS: RK4 at the default integrator_step
# of 0.1 ms; ME: CVode at rtol 1e-10 (absolute tolerance rtol x nominal 1); Fx is in N (m g = 14715 N),
# omega reaches 300 rad/s while the wheel spins.
WHEEL_CS_TOL = {"v": 1e-9, "x": 1e-8, "omega": 1e-8, "u_act": 1e-10, "slip": 1e-10, "Fx": 1e-5, "a": 1e-9}
WHEEL_ME_TOL = {"v": 1e-6, "x": 1e-6, "omega": 1e-5, "u_act": 1e-6, "slip": 1e-6, "Fx": 1e-2, "a": 1e-6}
# u from -2 to 3 m/s2 (drive and brake), grade +-3 deg, friction from 0.1 to 0.8, lowest at full
# drive: there the wheel spins up far beyond the peak of the friction curve
WHEEL_INPUTS = (("u", "theta", "mu", "s"), (lambda t: 0.5 + 2.5 * np.sin(0.6 * t),
                                            lambda t: 0.05 * np.sin(0.25 * t),
                                            lambda t: 0.45 - 0.35 * np.sin(0.6 * t),
                                            lambda t: 0.9 * np.sin(3.0 * t)))


@pytest.mark.parametrize("interface", ["CoSimulation", "ModelExchange"])
@pytest.mark.parametrize("suffix", SUFFIXES)
def test_wheel_matches_reference(built_fmus, suffix, interface):
    """20 s from 18 m/s, free rolling, with drive, braking, grade and changing friction; every
    output within WHEEL_CS_TOL (CS, RK4) or WHEEL_ME_TOL (ME, CVode) of the reference."""
    stop = 20.0
    cs = interface == "CoSimulation"
    table = (signals if cs else step_signals)(*WHEEL_INPUTS, stop)
    result = simulate(built_fmus["VehicleLongitudinalWheel" + suffix], interface, table, stop, v0=18.0, x0=1.0)
    times = result["time"]
    assert np.allclose(times, np.arange(0, stop + H / 2, H), atol=1e-12)
    held = held_values(table, WHEEL_INPUTS[0], times) if cs else step_values(*WHEEL_INPUTS, times)
    ref = held_input_reference(lambda t, x, u, theta, mu, s: wheel_rhs(t, x, u, theta, mu), [18.0, 1.0, 60.0, 0.0],
                               times, held)
    # outputs at t[k+1] use the inputs of [t[k], t[k+1]] in CS and those after t[k+1] in ME
    after = [k if cs else min(k + 1, len(held) - 1) for k in range(len(ref))]
    algebraic = np.array([wheel_outputs(x, *held[j][:3])[:3] for x, j in zip(ref, after)])
    errors = _max_error(result, ref, ("v", "x", "omega", "u_act"))
    errors.update(_max_error(result, algebraic, ("slip", "Fx", "a")))
    _check(errors, WHEEL_CS_TOL if cs else WHEEL_ME_TOL)
    assert np.ptp(result["v"]) > 5 and result["slip"].max() > 0.5 and result["slip"].min() < -0.005


@pytest.mark.parametrize("interface", ["CoSimulation", "ModelExchange"])
def test_wheel_fmi2_and_fmi3_agree(built_fmus, interface):
    table = (signals if interface == "CoSimulation" else step_signals)(*WHEEL_INPUTS, 10.0)
    a, b = (simulate(built_fmus["VehicleLongitudinalWheel" + s], interface, table, 10.0, v0=15.0) for s in SUFFIXES)
    tol = 1e-12 if interface == "CoSimulation" else 1e-10
    for name in a.dtype.names:
        assert np.max(np.abs(a[name] - b[name])) <= tol * max(1.0, np.max(np.abs(a[name]))), name


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_wheel_ignores_the_slip_input(built_fmus, suffix):
    """s is accepted for the interface only: any s gives bit-identical results."""
    runs = []
    for s in (0.0, 0.9):
        with Plant(built_fmus["VehicleLongitudinalWheel" + suffix]) as plant:
            plant.initialize(v0=20.0, u=1.0, s=s)
            runs.append(plant.run(0.0, 0.01, 200, ("v", "x", "a", "slip", "omega", "Fx", "u_act"),
                                  lambda t, s=s: {"s": s * math.sin(t)}))
    assert np.array_equal(*runs)


# ---- VehicleLongitudinalWheel physics ----------------------------------------------------------------

def m_eff(p=WHEEL):
    return p["m"] + p["J_w"] / p["R"] ** 2


F_PEAK = max(burckhardt(s) for s in np.linspace(0, 1, 100001))  # 1.1700 at s = 0.170


def quasi_steady_acceleration(u_act, v, slip, p=WHEEL):
    """Acceleration at constant slip on a flat road: body m a = Fx - F_res and wheel
    (J_w / R^2) d(R omega)/dt = m_eff u_act - Fx with R omega = v (1 + slip) give
    a = (m_eff u_act - F_res) / (m_eff + slip J_w / R^2) (slip to first order)."""
    res = np.array([resistance(x, 0.0, p) for x in v])
    return (m_eff(p) * u_act - res) / (m_eff(p) + slip * p["J_w"] / p["R"] ** 2)


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_wheel_at_rest_stays_exactly_at_rest(built_fmus, suffix):
    """u = 0 on a flat road, and also u < 0 (a brake cannot push the car backwards): every output
    is exactly 0 for 100 s."""
    names = ("v", "x", "a", "slip", "omega", "Fx")
    for u in (0.0, -3.0):
        with Plant(built_fmus["VehicleLongitudinalWheel" + suffix]) as plant:
            plant.initialize(u=u, s=0.5)
            out = plant.run(0.0, 0.1, 1000, names)
        assert np.all(out == 0.0), (u, np.abs(out).max(axis=0))


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_wheel_on_dry_road_has_small_slip_and_follows_the_lagged_command(built_fmus, suffix):
    """mu = 1, u = 2 m/s2 from 20 m/s: u_act = u (1 - exp(-t / tau_act)) exactly (to RK4
    accuracy); after the lag (t >= 2 s = 10 tau_act) the acceleration is the quasi-steady
    a = (m_eff u_act - F_res(v)) / (m_eff + slip J_w / R^2), m_eff = m + J_w / R^2, within 1e-4
    m/s2, i.e. a = u_act - F_res / m_eff (drag, rolling resistance and grade shared with the
    wheel's rotating inertia) less the share of the slipping wheel, slip a J_w / (R^2 m_eff)
    ~ 4e-4 m/s2; the slip is positive and below 1 %, and the tyre force it gives, m g f(slip),
    is what accelerates the car: m a + F_res(v)."""
    with Plant(built_fmus["VehicleLongitudinalWheel" + suffix]) as plant:
        plant.initialize(v0=20.0, u=2.0)
        out = plant.run(0.0, 0.01, 500, ("v", "a", "slip", "u_act", "Fx"))
    t = 0.01 * np.arange(1, 501)
    v, a, slip, u_act, fx = out.T
    assert u_act == pytest.approx(2.0 * (1 - np.exp(-t / WHEEL["tau_act"])), abs=1e-12)
    late = t >= 2.0
    assert np.max(np.abs(a[late] - quasi_steady_acceleration(u_act, v, slip)[late])) < 1e-4
    assert np.max(np.abs(a[late] - (u_act - np.array([resistance(x, 0.0) for x in v]) / m_eff())[late])) < 1e-3
    assert np.all((slip[late] > 0) & (slip[late] < 0.01))
    weight = WHEEL["m"] * WHEEL["g"]
    needed = WHEEL["m"] * a + np.array([resistance(x, 0.0) for x in v])
    assert fx == pytest.approx(needed, rel=1e-12, abs=1e-9)
    assert weight * np.array([burckhardt(x) for x in slip]) == pytest.approx(needed, rel=1e-12)


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_wheel_on_ice_saturates_the_tyre_force(built_fmus, suffix):
    """mu = 0.1, u = 3 m/s2 from 20 m/s: the tyre cannot transmit it, the wheel spins up (slip
    -> 1, growing), |Fx| <= 1.17 mu m g (the curve's peak) at all times and falls towards
    f(1) mu m g = 0.76 mu m g (within 5 % after 10 s); the acceleration stays below 1.17 mu g,
    far below u - F_res / m of the point-mass plant."""
    mu = 0.1
    with Plant(built_fmus["VehicleLongitudinalWheel" + suffix]) as plant:
        plant.initialize(v0=20.0, u=3.0, mu=mu)
        v, a, slip, fx, omega = plant.run(0.0, 0.01, 1000, ("v", "a", "slip", "Fx", "omega")).T
    weight = WHEEL["m"] * WHEEL["g"]
    assert np.all(np.abs(fx) <= F_PEAK * mu * weight * (1 + 1e-12))
    assert np.all(a <= F_PEAK * mu * WHEEL["g"])
    assert np.all(np.diff(slip[100:]) > 0) and slip[-1] > 0.95
    assert np.all(np.diff(fx[200:]) < 0) and 1.0 < fx[-1] / (burckhardt(1.0) * mu * weight) < 1.05
    assert WHEEL["R"] * omega[-1] > 5 * v[-1]  # spinning
    assert a[-1] < 0.2 * (3.0 - resistance(v[-1], 0.0) / WHEEL["m"])


@pytest.mark.parametrize("suffix", SUFFIXES)
@pytest.mark.parametrize("mu", [1.0, 0.1])
def test_wheel_braking_gives_negative_slip(built_fmus, suffix, mu):
    """u = -3 m/s2 from 20 m/s: slip < 0 throughout. On a dry road the slip stays small (> -2 %)
    and the deceleration is the quasi-steady one of the driving case (to 1e-4 m/s2); on ice (mu = 0.1) the wheel locks: slip -> -1, omega ~ 0,
    Fx -> -f(1) mu m g, and the deceleration is limited to about 0.76 mu g plus resistances."""
    with Plant(built_fmus["VehicleLongitudinalWheel" + suffix]) as plant:
        plant.initialize(v0=20.0, u=-3.0, mu=mu)
        v, a, slip, fx, omega, u_act = plant.run(0.0, 0.01, 300, ("v", "a", "slip", "Fx", "omega", "u_act")).T
    assert np.all(slip < 0)
    if mu == 1.0:
        assert slip.min() > -0.02
        late = slice(150, None)
        assert np.max(np.abs(a[late] - quasi_steady_acceleration(u_act, v, slip)[late])) < 1e-4
    else:
        assert slip[-1] < -0.99 and abs(omega[-1]) < 0.5
        assert fx[-1] == pytest.approx(-burckhardt(1.0) * mu * WHEEL["m"] * WHEEL["g"], rel=0.01)
        assert a[-1] == pytest.approx((fx[-1] - resistance(v[-1], 0.0)) / WHEEL["m"], rel=1e-9)
        assert -1.2 < a[-1] < -0.7


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_wheel_slip_output_stays_in_range(built_fmus, suffix):
    """An aggressive random drive / brake sequence (new values every 0.5 s) with friction from 0
    to 1.2, from 10 m/s, over ramps: slip in [-1, 1] at every step and all outputs finite."""
    rng = np.random.default_rng(7)
    u = rng.uniform(-8, 6, 60)
    mu = rng.uniform(0.0, 1.2, 60)
    theta = rng.uniform(-0.1, 0.1, 60)
    with Plant(built_fmus["VehicleLongitudinalWheel" + suffix]) as plant:
        plant.initialize(v0=10.0)
        out = plant.run(0.0, 0.01, 3000, ("slip", "v", "omega", "Fx"),
                        lambda t: {"u": u[int(t / 0.5 + 1e-9)], "mu": mu[int(t / 0.5 + 1e-9)],
                                   "theta": theta[int(t / 0.5 + 1e-9)]})
    assert np.all(np.isfinite(out))
    assert np.all(np.abs(out[:, 0]) <= 1.0) and out[:, 0].max() > 0.5 and out[:, 0].min() < -0.5


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_wheel_default_integrator_step_is_converged(built_fmus, suffix):
    """The default integrator_step (0.1 ms) against 0.025 ms over 5 s with saturating inputs,
    from rest (where the wheel dynamics are fastest): max difference below 1e-8 in v, R omega."""
    def run(step):
        with Plant(built_fmus["VehicleLongitudinalWheel" + suffix]) as plant:
            plant.initialize(integrator_step=step)
            return plant.run(0.0, 0.01, 500, ("v", "omega", "slip"),
                             lambda t: {"u": 3.0 * math.sin(2 * t), "mu": 0.3 + 0.7 * (t > 2)})
    default, fine = run(1e-4), run(2.5e-5)
    assert np.max(np.abs(default[:, 0] - fine[:, 0])) < 1e-8
    assert np.max(np.abs(default[:, 1] - fine[:, 1])) * WHEEL["R"] < 1e-8


# ---- BicycleNonlinear against the reference --------------------------------------------------------

LAT_NAMES = ("y", "ydot", "psi", "psidot", "X", "Y")
NL_CS_TOL = {"y": 1e-7, "ydot": 1e-7, "psi": 1e-7, "psidot": 1e-7, "X": 1e-7, "Y": 1e-7,
             "alpha_f": 1e-7, "alpha_r": 1e-7, "Fyf": 1e-4, "Fyr": 1e-4}
NL_ME_TOL = {"y": 1e-6, "ydot": 1e-6, "psi": 1e-6, "psidot": 1e-6, "X": 1e-6, "Y": 1e-6,
             "alpha_f": 1e-6, "alpha_r": 1e-6, "Fyf": 1e-2, "Fyr": 1e-2}
NL_CASES = {  # (parameters, steering amplitude [rad]): far into the nonlinear range
    "car-20": ({"vx": 20.0}, 0.3),
    "car-5": ({"vx": 5.0}, 0.6),
    "small-1": ({**SMALL_CAR, "vx": 1.0}, 0.35),
    "small-3": ({**SMALL_CAR, "vx": 3.0}, 0.35),
}


@pytest.mark.parametrize("interface", ["CoSimulation", "ModelExchange"])
@pytest.mark.parametrize("suffix", SUFFIXES)
@pytest.mark.parametrize("case", list(NL_CASES))
def test_bicycle_nonlinear_matches_reference(built_fmus, suffix, interface, case):
    """10 s of large sinusoidal steering from a non-zero state (passenger car at 20 and 5 m/s,
    small car at 1 and 3 m/s); states, slip angles and forces within NL_CS_TOL / NL_ME_TOL."""
    params, amplitude = NL_CASES[case]
    stop = 10.0
    cs = interface == "CoSimulation"
    inputs = (("delta",), (lambda t: amplitude * np.sin(1.1 * t) * np.minimum(1.0, t),))
    table = (signals if cs else step_signals)(*inputs, stop)
    x0 = {"y0": 0.5, "ydot0": 0.1, "psi0": 0.2, "psidot0": -0.05, "X0": 1.0, "Y0": -2.0}
    result = simulate(built_fmus["BicycleNonlinear" + suffix], interface, table, stop, **params, **x0)
    p = {**NONLINEAR, **params}
    held = held_values(table, ("delta",), result["time"]) if cs else step_values(*inputs, result["time"])
    ref = held_input_reference(lambda t, y, d: nonlinear_rhs(t, y, d, p), list(x0.values()), result["time"], held)
    after = [k if cs else min(k + 1, len(held) - 1) for k in range(len(ref))]
    forces = np.array([nonlinear_forces(x, held[j][0], p) for x, j in zip(ref, after)])
    errors = _max_error(result, ref, LAT_NAMES)
    errors.update(_max_error(result, forces, ("alpha_f", "alpha_r", "Fyf", "Fyr")))
    _check(errors, NL_CS_TOL if cs else NL_ME_TOL)
    assert np.array_equal(result["vy"], result["ydot"])
    L = p["lf"] + p["lr"]  # beyond 0.4 D the linear tyre is > 4 % off
    assert np.max(np.abs(result["Fyf"])) > 0.4 * p["mu"] * p["m"] * p["g"] * p["lr"] / L


@pytest.mark.parametrize("interface", ["CoSimulation", "ModelExchange"])
def test_bicycle_nonlinear_fmi2_and_fmi3_agree(built_fmus, interface):
    inputs = (("delta",), (lambda t: 0.2 * np.sin(1.3 * t),))
    table = (signals if interface == "CoSimulation" else step_signals)(*inputs, 10.0)
    a, b = (simulate(built_fmus["BicycleNonlinear" + s], interface, table, 10.0, vx=15.0) for s in SUFFIXES)
    tol = 1e-12 if interface == "CoSimulation" else 1e-10
    for name in a.dtype.names:
        assert np.max(np.abs(a[name] - b[name])) <= tol * max(1.0, np.max(np.abs(a[name]))), name


# ---- BicycleNonlinear physics -------------------------------------------------------------------------

SMALL_STEER_CASES = {"car-10": {"vx": 10.0}, "car-25": {"vx": 25.0}, "small-1": {**SMALL_CAR, "vx": 1.0},
                     "small-3": {**SMALL_CAR, "vx": 3.0}}


@pytest.mark.parametrize("suffix", SUFFIXES)
@pytest.mark.parametrize("case", list(SMALL_STEER_CASES))
def test_small_steering_reduces_to_bicycle_lateral(built_fmus, suffix, case):
    """delta up to 2 mrad with a non-zero initial state: the twin and BicycleLateral (same
    parameters, same RK4) agree to 5e-5 of each signal's range in y, ydot, psi, psidot and 5e-5 m
    in X, Y over 10 s. The difference is the cubic term of the tyre curve and of the slip angle,
    relative size (B alpha)^2 C^2 / 6 + alpha^2 / 3 for E = -1 (~1.5e-5 here)."""
    params = SMALL_STEER_CASES[case]
    start = dict(params, ydot0=0.002 * params["vx"], psidot0=0.001)
    runs = {}
    for plant in ("BicycleNonlinear", "BicycleLateral"):
        with Plant(built_fmus[plant + suffix]) as fmu:
            fmu.initialize(**start)
            runs[plant] = fmu.run(0.0, 0.01, 1000, LAT_NAMES,
                                  lambda t: {"delta": 0.002 * math.sin(1.7 * t) * math.cos(0.3 * t)})
    nonlinear, linear = runs["BicycleNonlinear"], runs["BicycleLateral"]
    for i, name in enumerate(LAT_NAMES):
        scale = 1.0 if name in ("X", "Y") else np.ptp(linear[:, i])
        assert np.max(np.abs(nonlinear[:, i] - linear[:, i])) <= 5e-5 * scale, name
    assert not np.array_equal(nonlinear, linear)


@pytest.mark.parametrize("suffix", SUFFIXES)
@pytest.mark.parametrize("mu", [1.0, 0.5])
def test_large_steering_saturates_at_mu_g(built_fmus, suffix, mu):
    """A steering ramp to 0.5 rad at 20 m/s: each axle force stays within mu Fz_axle, and the
    lateral acceleration ydot' + vx psidot (measured from the outputs: central differences of
    ydot on a 1 ms grid) stays below mu g (1 + 1e-3) while exceeding 0.8 mu g, where the linear
    model's steady-state value would be far beyond (vx^2 delta / (L + K_us vx^2) = 2.5 g)."""
    vx, h = 20.0, 1e-3
    L = LAT["lf"] + LAT["lr"]
    with Plant(built_fmus["BicycleNonlinear" + suffix]) as plant:
        plant.initialize(vx=vx, mu=mu)
        out = plant.run(0.0, h, 6000, ("ydot", "psidot", "Fyf", "Fyr"), lambda t: {"delta": 0.5 * min(1.0, t / 2)})
    ydot, psidot, fyf, fyr = out.T
    weight = LAT["m"] * 9.81
    assert np.all(np.abs(fyf) <= mu * weight * LAT["lr"] / L * (1 + 1e-12))
    assert np.all(np.abs(fyr) <= mu * weight * LAT["lf"] / L * (1 + 1e-12))
    ay = (ydot[2:] - ydot[:-2]) / (2 * h) + vx * psidot[1:-1]
    assert np.max(np.abs(ay)) <= mu * 9.81 * (1 + 1e-3)
    assert np.max(np.abs(ay)) > 0.8 * mu * 9.81
    K_us = LAT["m"] / L * (LAT["lr"] / (2 * LAT["Cf"]) - LAT["lf"] / (2 * LAT["Cr"]))
    assert vx**2 * 0.5 / (L + K_us * vx**2) > 2.4 * 9.81


@pytest.mark.parametrize("suffix", SUFFIXES)
@pytest.mark.parametrize("vx,params", [(1.0, SMALL_CAR), (0.3, SMALL_CAR), (20.0, {}), (0.05, {})])
def test_bicycle_nonlinear_is_well_posed_at_low_and_high_speed(built_fmus, suffix, vx, params):
    """Constant steering 0.1 rad for 20 s from rest (small car at 1 and 0.3 m/s, passenger car at
    20 m/s and at 0.05 m/s, where the tyre forces fade) at the default integrator_step: finite and
    settled; at low speed the yaw rate is the linear theory's vx delta / (L + K_us vx^2) (nearly
    kinematic; the tyres are linear there) to 1 %."""
    delta = 0.1
    with Plant(built_fmus["BicycleNonlinear" + suffix]) as plant:
        plant.initialize(vx=vx, delta=delta, **params)
        out = plant.run(0.0, 0.05, 400, ("ydot", "psidot", "alpha_f", "alpha_r"))
    assert np.all(np.isfinite(out))
    assert abs(out[-1, 1] - out[-2, 1]) < 1e-9 * max(1.0, abs(out[-1, 1]))  # settled
    p = {**LAT, **params}
    L = p["lf"] + p["lr"]
    K_us = p["m"] / L * (p["lr"] / (2 * p["Cf"]) - p["lf"] / (2 * p["Cr"]))
    if vx <= 1.0:
        assert out[-1, 1] == pytest.approx(vx * delta / (L + K_us * vx**2), rel=1e-2)
    else:
        assert abs(out[-1, 2]) > 0.05  # passenger car at 20 m/s, 0.1 rad: well into the nonlinear range


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_mu_is_tunable_between_steps(built_fmus, suffix):
    with Plant(built_fmus["BicycleNonlinear" + suffix]) as plant:
        plant.initialize(vx=20.0, delta=0.2)
        plant.run(0.0, 0.01, 100, ("psidot",))
        plant.set(mu=0.3)
        out = plant.run(1.0, 0.01, 300, ("Fyf", "Fyr"))
    L = LAT["lf"] + LAT["lr"]
    assert np.max(np.abs(out[:, 0])) <= 0.3 * LAT["m"] * 9.81 * LAT["lr"] / L * (1 + 1e-12)


# ---- parameter validation and runtime checks ------------------------------------------------------------

BAD_PARAMETERS = [
    ("VehicleLongitudinalWheel", "m", 0.0, "parameter m = 0 is out of range: must be > 0"),
    ("VehicleLongitudinalWheel", "R", 0.0, "parameter R = 0 is out of range: must be > 0"),
    ("VehicleLongitudinalWheel", "R", -0.3, "parameter R = -0.3 is out of range: must be > 0"),
    ("VehicleLongitudinalWheel", "J_w", 0.0, "parameter J_w = 0 is out of range: must be > 0"),
    ("VehicleLongitudinalWheel", "tau_act", 0.0, "parameter tau_act = 0 is out of range: must be > 0"),
    ("VehicleLongitudinalWheel", "eps", -1.0, "parameter eps = -1 is out of range: must be > 0"),
    ("VehicleLongitudinalWheel", "c2", 0.0, "parameter c2 = 0 is out of range: must be > 0"),
    ("VehicleLongitudinalWheel", "c3", -0.1, "parameter c3 = -0.1 is out of range: must be >= 0"),
    ("VehicleLongitudinalWheel", "c3", 2.0, ("parameter c3 = 2 is out of range: the friction curve f(1) = "
                                             "c1 (1 - exp(-c2)) - c3 = -0.7199 must be >= 0")),
    ("VehicleLongitudinalWheel", "integrator_step", 0.0, "parameter integrator_step = 0 is out of range: must be > 0"),
    ("BicycleNonlinear", "vx", 0.0, "parameter vx = 0 is out of range: must be > 0"),
    ("BicycleNonlinear", "vx", -3.0, "parameter vx = -3 is out of range: must be > 0"),
    ("BicycleNonlinear", "m", -1.0, "parameter m = -1 is out of range: must be > 0"),
    ("BicycleNonlinear", "Cf", 0.0, "parameter Cf = 0 is out of range: must be > 0"),
    ("BicycleNonlinear", "mu", 0.0, "parameter mu = 0 is out of range: must be > 0"),
    ("BicycleNonlinear", "C", 2.5, "parameter C = 2.5 is out of range: must be <= 2"),
    ("BicycleNonlinear", "E", 1.5, "parameter E = 1.5 is out of range: must be <= 1"),
    ("BicycleNonlinear", "g", 0.0, "parameter g = 0 is out of range: must be > 0"),
]


@pytest.mark.parametrize("suffix", SUFFIXES)
@pytest.mark.parametrize("name,parameter,value,message", BAD_PARAMETERS)
def test_invalid_parameter_fails_exit_initialization(built_fmus, suffix, name, parameter, value, message):
    with Plant(built_fmus[name + suffix]) as plant:
        plant.set(**{parameter: value})
        plant.enter_initialization()
        with pytest.raises(FMICallException) as info:
            plant.fmu.exitInitializationMode()
        assert info.value.status == 3
        function = "fmi3ExitInitializationMode" if suffix else "fmi2ExitInitializationMode"
        errors = [text for status, category, text in plant.messages if (status, category) == (3, "logStatusError")]
        assert len(errors) == 1 and errors[0].startswith(f"{function}: {message}"), errors


def _failing_step(plant, inputs, steps=100):
    """Run until doStep fails; return the error messages."""
    with pytest.raises(FMICallException) as info:
        plant.run(0.0, 0.01, steps, (), lambda t: inputs)
    assert info.value.status == 3
    return [text for status, category, text in plant.messages if (status, category) == (3, "logStatusError")]


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_non_finite_state_fails_the_step(built_fmus, suffix):
    fn = "fmi3DoStep" if suffix else "fmi2DoStep"
    with Plant(built_fmus["VehicleLongitudinalWheel" + suffix]) as plant:
        plant.initialize(v0=10.0)
        errors = _failing_step(plant, {"u": math.nan})
    assert len(errors) == 1 and errors[0].startswith(f"{fn}: at t = 0.01: non-finite state v = ")
    assert "u_act = nan (inputs u = nan" in errors[0]
    with Plant(built_fmus["BicycleNonlinear" + suffix]) as plant:
        plant.initialize()
        errors = _failing_step(plant, {"delta": math.inf})
    assert len(errors) == 1 and errors[0].startswith(f"{fn}: at t = 0.01: non-finite state y = ")
    assert "(input delta = inf)" in errors[0]


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_too_large_integrator_step_for_the_wheel_fails_with_the_limit(built_fmus, suffix):
    """integrator_step = 1 ms is fine at 20 m/s (eigenvalue ~ -430 1/s) but not when the car slows
    below ~ 3 m/s: doStep fails naming the eigenvalue and the step RK4 needs, before RK4's
    instability corrupts the run."""
    fn = "fmi3DoStep" if suffix else "fmi2DoStep"
    with Plant(built_fmus["VehicleLongitudinalWheel" + suffix]) as plant:
        plant.initialize(v0=20.0, integrator_step=1e-3)
        v = plant.run(0.0, 0.01, 100, ("v",))[:, 0]  # 1 s at ~20 m/s
        assert v[-1] > 19
        with pytest.raises(FMICallException):
            plant.run(1.0, 0.01, 2000, ("v",), lambda t: {"u": -4.0})
    errors = [text for status, category, text in plant.messages if (status, category) == (3, "logStatusError")]
    assert len(errors) == 1 and errors[0].startswith(f"{fn}: at t = ")
    assert "integrator_step = 0.001 s is too large for the wheel-slip dynamics at v = " in errors[0]
    assert "RK4 needs integrator_step <= " in errors[0]


# ---- validity and the one-line swap -------------------------------------------------------------------

@pytest.mark.parametrize("stem", [f"{p}{s}" for p in ("VehicleLongitudinalWheel", "BicycleNonlinear") for s in SUFFIXES])
def test_fmpy_validation_finds_no_problems(built_fmus, stem):
    assert validate_fmu(str(built_fmus[stem])) == []


def _interface(path):
    info = read_fmu_info(path)
    inputs = {n: v for n, v in info.variables.items() if v.causality == "input"}
    outputs = {n: v for n, v in info.variables.items() if v.causality == "output"}
    parameters = {n for n, v in info.variables.items() if v.causality == "parameter"}
    return info, inputs, outputs, parameters


SWAPS = [("VehicleLongitudinalWheel", "VehicleLongitudinal", "longitudinal_plant"),
         ("BicycleNonlinear", "BicycleLateral", "lateral_plant")]


@pytest.mark.parametrize("suffix", SUFFIXES)
@pytest.mark.parametrize("twin,simple,role", SWAPS)
def test_twin_offers_the_interface_of_its_role(built_fmus, suffix, twin, simple, role):
    """The twin passes the role check of the simple plant, offers every input and output of the
    simple plant with the same unit, and the parameters scenarios set on the simple plant (all
    but VehicleLongitudinal's k_beta, the rolling-resistance slip gain, which has no meaning when
    the plant computes its slip), with the same defaults."""
    _, inputs, outputs, parameters = _interface(built_fmus[twin + suffix])
    assert interface_problems(ROLES[role], inputs, outputs) == []
    _, simple_inputs, simple_outputs, simple_parameters = _interface(built_fmus[simple + suffix])
    for mine, theirs in ((inputs, simple_inputs), (outputs, simple_outputs)):
        for name, var in theirs.items():
            assert name in mine and mine[name].unit == var.unit, name
    shared = simple_parameters - {"k_beta"}
    assert shared <= parameters
    twin_md, simple_md = (read_model_description(str(built_fmus[n + suffix])) for n in (twin, simple))
    starts = {v.name: v.start for v in twin_md.modelVariables}
    assert {n: starts[n] for n in shared if n != "integrator_step"} == \
        {v.name: v.start for v in simple_md.modelVariables if v.name in shared and v.name != "integrator_step"}


def test_a_role_check_catches_a_twin_without_the_interface(built_fmus):
    """The check the swap relies on is not vacuous: the wheel twin lacks the lateral role."""
    _, inputs, outputs, _ = _interface(built_fmus["VehicleLongitudinalWheel"])
    problems = interface_problems(ROLES["lateral_plant"], inputs, outputs)
    assert problems and "lacks what role 'lateral_plant' requires: inputs delta" in problems[0]


def test_scipy_reference_is_converged():
    """The references themselves: DOP853 at rtol 1e-12 agrees with Radau (a stiff solver) on the
    wheel from rest, where it is stiffest, to 1e-9."""
    args = (2.0, 0.0, 0.4)
    sols = [solve_ivp(wheel_rhs, (0, 2.0), [0.0, 0.0, 0.0, 0.0], method=m, rtol=1e-12, atol=1e-12, args=args)
            for m in ("DOP853", "Radau")]
    assert np.max(np.abs(sols[0].y[:, -1] - sols[1].y[:, -1])) < 1e-9


@pytest.mark.parametrize("scenario", ["demo_pi_speed", "paper1_adaptive"])
def test_one_line_swap_runs_the_scenario(built_fmus, tmp_path, scenario):
    """The run file with only its `fmu:` line changed to the wheel twin runs end to end through
    the CLI (role check included); the speed follows the point mass's within 1 m/s (the
    differences: actuator lag, the wheel's inertia, no slip factor on the rolling resistance)."""
    import json
    import shutil

    import pandas as pd
    from project import SCENARIOS

    from cosim.cli import main

    for csv in SCENARIOS.glob("*.csv"):
        shutil.copy(csv, tmp_path)
    text = (SCENARIOS / f"{scenario}.yaml").read_text()
    simple_line = next(line for line in text.splitlines() if "fmu: ../fmus/build/VehicleLongitudinal.fmu" in line)
    speeds = {}
    for plant in ("VehicleLongitudinal", "VehicleLongitudinalWheel"):
        run_file = tmp_path / f"{plant}.yaml"
        run_file.write_text(text.replace(simple_line, simple_line.replace(
            "../fmus/build/VehicleLongitudinal.fmu", str(built_fmus[plant]))))
        out = tmp_path / plant
        assert main(["run", str(run_file), "--out", str(out), "-q"]) == 0
        assert json.loads((out / "run.json").read_text())["status"] == "ok"
        speeds[plant] = pd.read_csv(out / "results.csv")["plant.v"].to_numpy()
    assert np.all(np.isfinite(speeds["VehicleLongitudinalWheel"]))
    assert np.max(np.abs(speeds["VehicleLongitudinalWheel"] - speeds["VehicleLongitudinal"])) < 1.0
    assert not np.array_equal(speeds["VehicleLongitudinalWheel"], speeds["VehicleLongitudinal"])
