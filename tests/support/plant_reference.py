"""Independent references of the plants, written from the equations in docs/fmus.md (not from
model.c), and helpers that drive a built FMU in fmpy with tables of inputs.

Shared by the FMU tests (tests/fmus/) and anything else that compares against the equations.
"""

from __future__ import annotations

import math

import numpy as np
from fmpy import simulate_fmu
from scipy.integrate import solve_ivp

H = 0.01  # communication / output interval [s]

# ---- independent references -------------------------------------------------------------------

LONG = dict(m=1500.0, Cd=0.30, rho=1.2, Af=2.2, Cr=0.015, g=9.81, k_beta=2.0, v_eps=0.1)
LAT = dict(vx=10.0, m=1575.0, Iz=2875.0, lf=1.2, lr=1.6, Cf=19000.0, Cr=33000.0)


def longitudinal_rhs(t, state, u, theta, s, p=LONG):
    """Paper 1 eq 2 with drag v|v|, smooth-sign rolling resistance and beta(s) = 1 + k min(|s|, 1)."""
    v, _ = state
    beta = 1 + p["k_beta"] * min(abs(s), 1.0)
    force = (p["m"] * u - 0.5 * p["Cd"] * p["rho"] * p["Af"] * v * abs(v)
             - p["Cr"] * beta * p["m"] * p["g"] * math.cos(theta) * math.tanh(v / p["v_eps"])
             - p["m"] * p["g"] * math.sin(theta))
    return [force / p["m"], v]


def bicycle_matrices(p=LAT):
    """A, B of the corrected linear bicycle model (controllers.md), per-tyre Cf, Cr."""
    m, Iz, lf, lr, Cf, Cr, vx = (p[k] for k in ("m", "Iz", "lf", "lr", "Cf", "Cr", "vx"))
    A = np.array([[0, 1, 0, 0],
                  [0, -2 * (Cf + Cr) / (m * vx), 0, -vx - 2 * (Cf * lf - Cr * lr) / (m * vx)],
                  [0, 0, 0, 1],
                  [0, -2 * (Cf * lf - Cr * lr) / (Iz * vx), 0, -2 * (Cf * lf**2 + Cr * lr**2) / (Iz * vx)]])
    B = np.array([0, 2 * Cf / m, 0, 2 * Cf * lf / Iz])
    return A, B


def bicycle_rhs(t, state, delta, p=LAT):
    A, B = bicycle_matrices(p)
    lateral = A @ state[:4] + B * delta
    psi, ydot = state[2], state[1]
    return [*lateral, p["vx"] * math.cos(psi) - ydot * math.sin(psi), p["vx"] * math.sin(psi) + ydot * math.cos(psi)]


def held_input_reference(rhs, x0, times, inputs):
    """Integrate interval by interval, inputs[k] held on [times[k], times[k+1]]; states at times[1:]."""
    x = np.array(x0, dtype=float)
    out = []
    for k in range(len(times) - 1):
        sol = solve_ivp(lambda t, y: rhs(t, y, *inputs[k]), (times[k], times[k + 1]), x, method="DOP853",
                        rtol=1e-12, atol=1e-12)
        x = sol.y[:, -1]
        out.append(x)
    return np.array(out)


def signals(names, functions, stop, dt=0.05):
    """An fmpy input table sampled every dt (fmpy interpolates linearly between the samples)."""
    t = np.arange(0.0, stop + dt / 2, dt)
    table = np.zeros(len(t), dtype=[("time", float)] + [(n, float) for n in names])
    table["time"] = t
    for name, f in zip(names, functions):
        table[name] = f(t)
    return table


def step_signals(names, functions, stop, period=0.5):
    """Piecewise-constant inputs: value f(t_i) on [t_i, t_i + period), as fmpy input events."""
    starts = np.arange(0.0, stop, period)
    rows = [(0.0, *[f(0.0) for f in functions])]
    for i, t in enumerate(starts[1:], start=1):
        rows.append((t, *[f(starts[i - 1]) for f in functions]))
        rows.append((t, *[f(t) for f in functions]))
    rows.append((stop, *[f(starts[-1]) for f in functions]))
    return np.array(rows, dtype=[("time", float)] + [(n, float) for n in names])


def step_values(names, functions, times, period=0.5):
    """The value of step_signals on each interval [times[k], times[k+1])."""
    starts = np.floor(times[:-1] / period + 1e-9) * period
    return list(zip(*(np.array([f(t) for t in starts]) for f in functions)))


def held_values(table, names, times):
    return list(zip(*(np.interp(times[:-1], table["time"], table[n]) for n in names)))


def simulate(path, interface, table, stop, **start):
    kwargs = dict(relative_tolerance=1e-10, solver="CVode", record_events=False) if interface == "ModelExchange" else {}
    return simulate_fmu(str(path), fmi_type=interface, start_time=0.0, stop_time=stop, output_interval=H,
                        input=table, start_values=start, **kwargs)


# Stated tolerances (maximum absolute error over the run). CS: RK4 with the default
# integrator_step of 1 ms has a global error far below them; ME: CVode at rtol 1e-10 (its
# absolute tolerance is rtol times the nominal value 1).


WHEEL = {"m": 1500.0, "Cd": 0.30, "rho": 1.2, "Af": 2.2, "Cr": 0.015, "g": 9.81, "v_eps": 0.1, "R": 0.3,
         "J_w": 4.8, "tau_act": 0.2, "c1": 1.2801, "c2": 23.99, "c3": 0.52, "eps": 1.0}
NONLINEAR = {**LAT, "mu": 1.0, "C": 1.3, "E": -1.0, "g": 9.81}
SMALL_CAR = {"m": 3.74, "Iz": 0.04712, "lf": 0.15875, "lr": 0.17145, "Cf": 47.0, "Cr": 50.5}  # F1TENTH-like, per tyre


def burckhardt(s, p=WHEEL):
    """Burckhardt's curve, signed: sign(s) (c1 (1 - exp(-c2 |s|)) - c3 |s|)."""
    return math.copysign(p["c1"] * (1 - math.exp(-p["c2"] * abs(s))) - p["c3"] * abs(s), s)


def wheel_slip(v, omega, p=WHEEL):
    """(R omega - v) / sqrt(max(|R omega|, |v|)^2 + eps^2), clipped to [-1, 1]."""
    rw = p["R"] * omega
    return float(np.clip((rw - v) / math.hypot(max(abs(rw), abs(v)), p["eps"]), -1.0, 1.0))


def resistance(v, theta, p=WHEEL):
    """Drag, rolling resistance and grade force [N] of the point mass (as VehicleLongitudinal, beta = 1)."""
    return (0.5 * p["Cd"] * p["rho"] * p["Af"] * v * abs(v)
            + p["Cr"] * p["m"] * p["g"] * math.cos(theta) * math.tanh(v / p["v_eps"])
            + p["m"] * p["g"] * math.sin(theta))


def wheel_outputs(state, u, theta, mu, p=WHEEL):
    """slip, Fx [N], a [m/s2] and the state derivatives at state = [v, x, omega, u_act]."""
    v, _, omega, u_act = state
    slip = wheel_slip(v, omega, p)
    fx = max(mu, 0.0) * p["m"] * p["g"] * math.cos(theta) * burckhardt(slip, p)
    torque = (p["m"] * p["R"] + p["J_w"] / p["R"]) * u_act  # gives u_act without slip, inertia included
    if u_act < 0:  # a brake opposes the wheel's rotation
        torque *= math.tanh(p["R"] * omega / p["v_eps"])
    a = (fx - resistance(v, theta, p)) / p["m"]
    derivatives = [a, v, (torque - p["R"] * fx) / p["J_w"], (u - u_act) / p["tau_act"]]
    return slip, fx, a, derivatives


def wheel_rhs(t, state, u, theta, mu, p=WHEEL):
    return wheel_outputs(state, u, theta, mu, p)[3]


def axle_force(alpha, stiffness, fz, p):
    """Magic Formula D sin(C atan(B a - E (B a - atan(B a)))), D = mu Fz, B = stiffness / (C D)."""
    D = p["mu"] * fz
    B = stiffness / (p["C"] * D)
    return D * math.sin(p["C"] * math.atan(B * alpha - p["E"] * (B * alpha - math.atan(B * alpha))))


def nonlinear_forces(state, delta, p=NONLINEAR):
    """alpha_f, alpha_r, Fyf, Fyr at state = [y, ydot, psi, psidot, X, Y]."""
    _, vy, _, r, _, _ = state
    vx = p["vx"]
    fade = min(1.0, vx / 0.1)  # below 0.1 m/s the forces fade with vx
    L = p["lf"] + p["lr"]
    alpha_f = delta - math.atan2(vy + p["lf"] * r, vx)
    alpha_r = -math.atan2(vy - p["lr"] * r, vx)
    fyf = fade * axle_force(alpha_f, 2 * p["Cf"], p["m"] * p["g"] * p["lr"] / L, p)
    fyr = fade * axle_force(alpha_r, 2 * p["Cr"], p["m"] * p["g"] * p["lf"] / L, p)
    return alpha_f, alpha_r, fyf, fyr


def nonlinear_rhs(t, state, delta, p=NONLINEAR):
    """Body-frame single track at constant vx: m (vy' + vx r) = Fyf cos(delta) + Fyr, ..."""
    _, vy, psi, r, _, _ = state
    _, _, fyf, fyr = nonlinear_forces(state, delta, p)
    vx = p["vx"]
    return [vy, (fyf * math.cos(delta) + fyr) / p["m"] - vx * r, r,
            (p["lf"] * fyf * math.cos(delta) - p["lr"] * fyr) / p["Iz"],
            vx * math.cos(psi) - vy * math.sin(psi), vx * math.sin(psi) + vy * math.cos(psi)]
