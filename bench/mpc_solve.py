"""Per-step time of the longitudinal and the lateral MPC (build + solve), pure Python, no FMU.

Longitudinal MPC (paper 1, ``--controller longitudinal``, the default):

Three ways to solve the same QP inside the same controller, over the same closed loop against
the Python model of eq 2 on a 100 s road profile (after ``shared/notes/controllers.md``, "Defaults
and road profile"):

- ``osqp``: the controller as shipped: OSQP set up once, per step only ``q, l, u`` and the values
  of ``P`` are updated, warm-started from the shifted previous plan; the QP data of this default
  configuration come from the fused path (``_FusedFirstOrderQP``, a dozen preallocated NumPy
  operations, bit for bit the reference path's data);
- ``osqp-unfused``: the same with ``fused=False``: the reference path (``VehiclePredictor``,
  ``CostBuilder``, the checked ``QPSolver.update``), which every other configuration takes;
- ``osqp-fixlin``: linearised once (``linearisation: fixed``, reference path): ``P`` is only
  updated when the weights change, which shows what the per-step re-linearisation costs;
- ``osqp-setup``: a new ``osqp.OSQP`` set up and solved every step (public API, cold);
- ``cvxpy``: a cvxpy problem built once with parameters (DPP: the cost is ``|R x|^2 + f'x`` with
  ``R`` the Cholesky factor of ``S``), re-solved every step by OSQP through cvxpy, warm-started;
- ``native``: the native controller FMU (``cosim export-controller``: the controller in C, OSQP's
  generated solver) in the same loop, driven through fmpy's ``FMU2Slave`` (``setReal`` of the four
  inputs, ``doStep``, ``getReal`` of the outputs: the time is these three calls); its ``osqp solve``
  column is the FMU's own ``solve_time`` output (wall time of ``osqp_solve`` measured in C).

The time is the wall time of ``controller.step`` (``time.perf_counter``), so it includes the
linearisation, the prediction and cost matrices, the adaptive weights and the bookkeeping.

Lateral MPC (paper 2, ``--controller lateral``; section "Lateral MPC" below): the controller
of ``controllers/lateral/mpc.py`` in closed loop with a pure-Python bicycle (the BicycleLateral
FMU's equations, RK4, no stepper) on two scenarios, MathWorks' obstacle at 10 m/s (passenger car)
and the small car's lane change at 3 m/s, for prediction horizons ``N`` with ``Nc = N / 2``:

- ``osqp``: as shipped (model scheduled at the measured speed, cached: the speed is constant;
  per step only ``q, l, u``; OSQP over-relaxation ``alpha = 1.0``);
- ``alpha-1.6``: the same with OSQP's default over-relaxation;
- ``relinearise``: no speed rounding (``vx_resolution: 0``) and the speed input grows by 1e-6 m/s
  every step, so every step is a new operating point: it re-discretises (ZOH), solves the Kalman
  DARE, rebuilds the prediction and updates ``P`` and ``A`` in OSQP (which refactorises);
- ``mismatch``: the fixed-model controller as shipped on a plant whose front tyres are 30 % stiffer
  and rear tyres 30 % softer than its model;
- ``adaptive``: the adaptive controller (``adaptation: stiffness``) on that plant: per step the
  stiffness EKF, and whenever the quantised estimate moves, a new model (ZOH, DARE, prediction,
  ``P`` and ``A`` in OSQP). ``x fixed`` is its mean step time over ``mismatch``'s (the goal of
  issue 16: at most 1.5); the mean, not the median, carries the rebuilds.

Times: wall time of ``controller.step`` (``time.perf_counter``) and OSQP's ``info.solve_time``, in
microseconds, median and 99th percentile over the run (the best of ``--repeat`` runs by median;
``mean``: the best mean; the runs of all variants interleaved);
the first step (the model built at the new speed) is excluded and reported as ``first``.

Usage::

    python bench/mpc_solve.py [--controller longitudinal|lateral|all] [--ny 10 20 50] [--N 10 20 50]
                              [--repeat 3]
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import platform
import time

import numpy as np
import osqp
import scipy.sparse as sp

import controllers
from controllers.longitudinal.mpc import LongitudinalMPC
from controllers.longitudinal.vehicle_model import VehicleParameters, acceleration


def road(t: float) -> tuple[float, float, float]:
    """``(v_ref [m/s], theta [rad], s [1])`` of the 100 s profile; grade changes ramp over 3 s."""

    def ramp(t0: float, a: float, b: float) -> float:
        return a + (b - a) * min(max((t - t0) / 3.0, 0.0), 1.0)

    deg = 0.0
    if 20 <= t < 38:
        deg = ramp(20, 0, 12)
    elif 38 <= t < 50:
        deg = ramp(38, 12, 0)
    elif 50 <= t < 68:
        deg = ramp(50, 0, -12)
    elif 68 <= t < 85:
        deg = ramp(68, -12, 0)
    elif t >= 85:
        deg = ramp(85, 0, 5)
    if t < 10:
        s = 0.1
    elif t < 30:
        s = 0.3
    elif t < 40:
        s = 0.65
    elif t < 58:
        s = 0.9
    elif t < 75:
        s = -0.2
    else:
        s = 0.1
    v_ref = 15.0 if 58 <= t < 75 else 20.0
    return v_ref, math.radians(deg), s


class SetupEachStep:
    """Solver stand-in with the controller's QPSolver interface: a fresh OSQP every step."""

    def __init__(self, template):
        self.settings = template.settings.osqp_kwargs()
        self.A = template._A.csc
        self.rows, self.cols, self.indptr = template._P.rows, template._P.cols, template._P.csc.indptr
        self.n = template.n
        self.P = self.q = self.l = self.u = None

    def reset(self):
        pass

    def update(self, *, q=None, l=None, u=None, P=None, A=None):
        self.q, self.l, self.u = q, l, u
        if P is not None:
            self.P = P[self.rows, self.cols]

    def update_values(self, q, l, u, Px):
        # the controller's fused path: values in P's pattern order, in buffers it overwrites
        self.q, self.l, self.u, self.P = q.copy(), l.copy(), u.copy(), Px.copy()

    def solve_fields(self, warm_start=True):
        P = sp.csc_matrix((self.P, self.rows, self.indptr), shape=(self.n, self.n))
        solver = osqp.OSQP()
        solver.setup(P, self.q, self.A, self.l, self.u, **self.settings)
        res = solver.solve(raise_error=False)
        return _fields(res.x, res.info.status, res.info.status_val, res.info.iter, res.info.solve_time,
                       res.info.obj_val)


class CvxpyBackend:
    """Solver stand-in: cvxpy problem with parameters, built once, solved by OSQP through cvxpy."""

    def __init__(self, template, eps):
        import cvxpy as cp

        self.rows, self.cols = template.P_rows, template.P_cols

        self.cp = cp
        n = template.n
        A = template._A.csc.toarray()
        self.x = cp.Variable(n)
        self.R, self.f = cp.Parameter((n, n)), cp.Parameter(n)
        self.l, self.u = cp.Parameter(A.shape[0]), cp.Parameter(A.shape[0])
        self.problem = cp.Problem(cp.Minimize(cp.sum_squares(self.R @ self.x) + self.f @ self.x),
                                  [A @ self.x >= self.l, A @ self.x <= self.u])
        self.eps = eps

    def reset(self):
        pass

    def update(self, *, q=None, l=None, u=None, P=None, A=None):
        self.f.value, self.l.value, self.u.value = q, l, u
        if P is not None:
            self.R.value = np.linalg.cholesky(P / 2.0).T  # S = R' R

    def update_values(self, q, l, u, Px):
        # the controller's fused path: P's upper triangle as values in its pattern order
        P = np.zeros((self.f.size, self.f.size))
        P[self.rows, self.cols] = Px
        self.update(q=q.copy(), l=l.copy(), u=u.copy(), P=P + np.triu(P, 1).T)

    def solve_fields(self, warm_start=True):
        self.problem.solve(solver=self.cp.OSQP, warm_start=True, eps_abs=self.eps, eps_rel=self.eps,
                           polish=False, max_iter=4000)
        stats = self.problem.solver_stats
        status_val = 1 if self.problem.status == "optimal" else 2
        return _fields(np.asarray(self.x.value), self.problem.status, status_val, stats.num_iters or 0,
                       stats.solve_time or 0.0, float(self.problem.value))


def _fields(x, status, status_val, iterations, solve_time, obj_val) -> tuple:
    """The fields of a successful :class:`QPResult`, as ``QPSolver.solve_fields`` returns them."""
    return (np.asarray(x), None, str(status), int(status_val), int(iterations), float(solve_time),
            float(obj_val), False, 0)


def _rk4(v: float, u: float, theta: float, s: float, plant: VehicleParameters, Ts: float) -> float:
    """Ten RK4 substeps of eq 2 over one sample (the plant; not timed)."""
    h = Ts / 10
    for _ in range(10):
        k1 = acceleration(v, u, theta, s, plant)
        k2 = acceleration(v + h / 2 * k1, u, theta, s, plant)
        k3 = acceleration(v + h / 2 * k2, u, theta, s, plant)
        k4 = acceleration(v + h * k3, u, theta, s, plant)
        v += h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return v


class NativeFMU:
    """The native controller FMU behind the controller's ``step`` interface (fmpy, FMI 2.0)."""

    def __init__(self, ny: int, folder: str):
        from pathlib import Path

        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave

        from cosim.export.native_controller import build_native_controller

        path = build_native_controller("longitudinal_mpc", Path(folder) / f"lmpc_{ny}.fmu", {"ny": ny})
        md = read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)),
                             modelIdentifier=md.coSimulation.modelIdentifier, instanceName="mpc")
        self.fmu.instantiate()
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()
        self.inputs = [self.vr[n] for n in ("v", "v_ref", "theta", "s")]
        self.outputs = [self.vr[n] for n in ("u", "solve_time", "iterations")]
        self.sample_period = 0.1

    def step(self, t: float, inputs: dict) -> dict:
        self.fmu.setReal(self.inputs, [inputs["v"], inputs["v_ref"], inputs["theta"], inputs["s"]])
        self.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=self.sample_period)
        u, solve_time, iterations = self.fmu.getReal(self.outputs)
        return {"u": u, "solve_time": solve_time, "iterations": iterations}

    def close(self) -> None:
        self.fmu.terminate()
        self.fmu.freeInstance()


def closed_loop(ny: int, variant: str, duration: float = 100.0, folder: str | None = None):
    """Per-step wall times [s], OSQP-reported solve times [s], iterations and the speed trace."""
    if variant == "native":
        mpc = NativeFMU(ny, folder)
        try:
            return _loop(mpc, duration)
        finally:
            mpc.close()
    params = {"ny": ny, "linearisation": "fixed"} if variant == "osqp-fixlin" else {"ny": ny}
    mpc = controllers.create("longitudinal_mpc", params)
    if variant == "osqp-unfused":
        mpc = LongitudinalMPC(mpc.config, fused=False)
    elif variant == "osqp-setup":
        mpc._qp = SetupEachStep(mpc._qp)
    elif variant == "cvxpy":
        mpc._qp = CvxpyBackend(mpc._qp, mpc.config.eps_abs)
    return _loop(mpc, duration)


def _loop(mpc, duration: float):
    plant = VehicleParameters()
    Ts, v = mpc.sample_period, 20.0
    wall, solve, iters, speeds = [], [], [], []
    for k in range(round(duration / Ts)):
        t = k * Ts
        v_ref, theta, s = road(t)
        t0 = time.perf_counter()
        out = mpc.step(t, {"v": v, "v_ref": v_ref, "theta": theta, "s": s})
        wall.append(time.perf_counter() - t0)
        solve.append(out["solve_time"])
        iters.append(out["iterations"])
        v = _rk4(v, out["u"], theta, s, plant, Ts)
        speeds.append(v)
    return np.array(wall), np.array(solve), np.array(iters), np.array(speeds)


def longitudinal_main(args) -> None:
    import tempfile

    variants = ["osqp", "osqp-unfused", "osqp-fixlin", "osqp-setup", "cvxpy", "native"]
    folder = tempfile.mkdtemp(prefix="cosim-bench-native-")
    print(f"python {platform.python_version()}, osqp {osqp.__version__}, {platform.machine()}, "
          f"{round(args.duration / 0.1)} steps per run, times in microseconds per controller step")
    header = f"{'ny':>3} {'variant':<12} {'median':>8} {'p99':>8} {'x osqp':>7} {'osqp solve':>10} {'iter med':>8} {'max |dv|':>9}"
    # max |dv|: largest speed difference to the "osqp" run [m/s] (same closed loop, different solver path)
    print(header)
    print("-" * len(header))
    for ny in args.ny:
        results = {name: closed_loop(ny, name, args.duration, folder) for name in variants}
        base = np.median(results["osqp"][0])
        for name in variants:
            wall, solve, iters, speeds = results[name]
            deviation = np.max(np.abs(speeds - results["osqp"][3]))
            print(f"{ny:>3} {name:<12} {np.median(wall) * 1e6:8.0f} {np.percentile(wall, 99) * 1e6:8.0f} "
                  f"{np.median(wall) / base:7.2f} {np.median(solve) * 1e6:10.1f} {np.median(iters):8.0f} {deviation:9.1e}")
    print()
    print("native FMU stepped by the C host (fmus/host/cosim_host.c, no Python in the loop), against the")
    print("VehicleLongitudinal FMU on a constant road (v_ref 25 m/s, theta 0.05 rad, s 0.3), 1000 steps:")
    print(f"{'ny':>3} {'doStep median':>14} {'p99':>8} {'x osqp (Python)':>16}")
    for ny in args.ny:
        steps = host_steps(ny, folder, args.duration)
        python = np.median(closed_loop(ny, "osqp", args.duration)[0])
        print(f"{ny:>3} {np.median(steps) * 1e6:14.1f} {np.percentile(steps, 99) * 1e6:8.1f} "
              f"{np.median(steps) / python:16.2f}")


def host_steps(ny: int, folder: str, duration: float) -> np.ndarray:
    """Wall times [s] of the native controller FMU's fmi2DoStep in the C host."""
    from pathlib import Path

    from cosim.export.host_run import run_in_host
    from cosim.fmubuild import build_all
    from cosim.scenario import parse_run_text
    from cosim.system import build_system

    plant = next(r.path for r in build_all(["VehicleLongitudinal"]) if r.fmi_version == 2)
    mpc = Path(folder) / f"lmpc_{ny}.fmu"
    text = (f"time: {{start: 0.0, stop: {duration}, step: 0.1}}\nalgorithm: jacobi\nparticipants:\n"
            f"  plant: {{fmu: '{plant}', parameters: {{v0: 20.0, theta: 0.05, s: 0.3}}}}\n"
            f"  mpc: {{fmu: '{mpc}', parameters: {{v_ref: 25.0, theta: 0.05, s: 0.3}}}}\n"
            f"connections:\n  - {{from: plant.v, to: mpc.v}}\n  - {{from: mpc.u, to: plant.u}}\nrecord: [mpc.u]\n")
    frame = run_in_host(build_system(parse_run_text(text, "host.yaml")), "native", timing=("mpc",))
    return frame["mpc.doStep_seconds"].to_numpy()[1:]



# ---------------------------------------------------------------------------------------------
# Lateral MPC (paper 2)

LATERAL_SCENARIOS = {
    "obstacle-10": ({"parameter_set": "passenger_car", "scenario": "obstacle", "lanes": 3, "start_lane": 1},
                    10.0, 10.0),
    "lanechange-3": ({"parameter_set": "small_car"}, 3.0, 8.0),
}
LATERAL_VARIANTS = ("osqp", "alpha-1.6", "relinearise", "mismatch", "adaptive")
MISMATCH = (1.3, 0.7)  # the plant's front / rear stiffness over the controller's model


def _bicycle_rk4(state: list[float], delta: float, p, vx: float, h: float, n: int) -> list[float]:
    """``n`` RK4 substeps of the BicycleLateral FMU's equations (the plant; not timed)."""
    cf, cr = 2.0 * p.Cf, 2.0 * p.Cr

    def rhs(s):
        ydot, psi, psidot = s[1], s[2], s[3]
        return (ydot,
                -(cf + cr) / (p.m * vx) * ydot + (-vx - (cf * p.lf - cr * p.lr) / (p.m * vx)) * psidot + cf / p.m * delta,
                psidot,
                -(cf * p.lf - cr * p.lr) / (p.Iz * vx) * ydot - (cf * p.lf**2 + cr * p.lr**2) / (p.Iz * vx) * psidot
                + cf * p.lf / p.Iz * delta,
                vx * math.cos(psi) - ydot * math.sin(psi), vx * math.sin(psi) + ydot * math.cos(psi))

    for _ in range(n):
        k1 = rhs(state)
        k2 = rhs([a + h / 2 * b for a, b in zip(state, k1)])
        k3 = rhs([a + h / 2 * b for a, b in zip(state, k2)])
        k4 = rhs([a + h * b for a, b in zip(state, k3)])
        state = [a + h / 6 * (b1 + 2 * b2 + 2 * b3 + b4) for a, b1, b2, b3, b4 in zip(state, k1, k2, k3, k4)]
    return state


def lateral_closed_loop(N: int, variant: str, scenario: str):
    """Wall times [s], OSQP solve times [s], iterations and the Y trace of one closed-loop run."""
    params, vx, duration = LATERAL_SCENARIOS[scenario]
    params = dict(params, N=N, Nc=max(N // 2, 1))
    if variant == "alpha-1.6":
        params["alpha"] = 1.6
    elif variant == "relinearise":
        params["vx_resolution"] = 0.0
    elif variant == "adaptive":
        params["adaptation"] = "stiffness"
    mpc = controllers.create("lateral_mpc", params)
    p, Ts = mpc.config.vehicle, mpc.sample_period
    if variant in ("mismatch", "adaptive"):
        p = dataclasses.replace(p, Cf=p.Cf * MISMATCH[0], Cr=p.Cr * MISMATCH[1])
    state = [0.0] * 6
    wall, solve, iters, Ys = [], [], [], []
    for k in range(round(duration / Ts)):
        y, ydot, psi, psidot, X, Y = state
        v_in = vx + (1e-6 * k if variant == "relinearise" else 0.0)
        inputs = {"y": y, "ydot": ydot, "psi": psi, "psidot": psidot, "X": X, "Y": Y, "vx": v_in, "delta": 0.0}
        t0 = time.perf_counter()
        out = mpc.step(k * Ts, inputs)
        wall.append(time.perf_counter() - t0)
        solve.append(out["solve_time"])
        iters.append(out["iterations"])
        Ys.append(Y)
        state = _bicycle_rk4(state, out["delta_cmd"], p, vx, 1e-3, round(Ts / 1e-3))
    return np.array(wall), np.array(solve), np.array(iters), np.array(Ys)


def lateral_main(args) -> None:
    print(f"lateral MPC: python {platform.python_version()}, osqp {osqp.__version__}, {platform.machine()}, "
          f"best of {args.repeat} runs by median, times in microseconds per controller step")
    header = (f"{'scenario':<13} {'N':>3} {'Nc':>3} {'variant':<12} {'median':>7} {'mean':>7} {'p99':>7} "
              f"{'first':>7} {'osqp med':>8} {'osqp p99':>8} {'iter med':>8} {'iter max':>8} {'max |dY|':>9} "
              f"{'x fixed':>7}")
    # max |dY|: largest lateral-position difference to the "osqp" run [m] (same loop, other solver path)
    print(header)
    print("-" * len(header))
    for scenario in LATERAL_SCENARIOS:
        for N in args.N:
            results: dict[str, list] = {name: [] for name in LATERAL_VARIANTS}
            for _ in range(args.repeat):  # interleaved: a slow spell of the machine hits every variant
                for name in LATERAL_VARIANTS:
                    results[name].append(lateral_closed_loop(N, name, scenario))
            runs = {name: min(r, key=lambda run: np.median(run[0][1:])) for name, r in results.items()}
            means = {name: min(np.mean(run[0][1:]) for run in r) for name, r in results.items()}
            for name, (wall, solve, iters, Ys) in runs.items():
                deviation = np.max(np.abs(Ys - runs["osqp"][3]))
                ratio = f"{means['adaptive'] / means['mismatch']:7.2f}" if name == "adaptive" else f"{'':>7}"
                print(f"{scenario:<13} {N:>3} {max(N // 2, 1):>3} {name:<12} {np.median(wall[1:]) * 1e6:7.0f} "
                      f"{means[name] * 1e6:7.0f} {np.percentile(wall[1:], 99) * 1e6:7.0f} {wall[0] * 1e6:7.0f} "
                      f"{np.median(solve[1:]) * 1e6:8.1f} {np.percentile(solve[1:], 99) * 1e6:8.1f} "
                      f"{np.median(iters[1:]):8.0f} {iters.max():8.0f} {deviation:9.1e} {ratio}")


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--controller", choices=["longitudinal", "lateral", "all"], default="longitudinal")
    parser.add_argument("--ny", type=int, nargs="+", default=[10, 20, 50], help="longitudinal horizons")
    parser.add_argument("--duration", type=float, default=100.0, help="longitudinal closed-loop length [s]")
    parser.add_argument("--N", type=int, nargs="+", default=[10, 20, 50], help="lateral prediction horizons")
    parser.add_argument("--repeat", type=int, default=3, help="lateral: runs per case, the best by median")
    args = parser.parse_args(argv)
    if args.controller in ("longitudinal", "all"):
        longitudinal_main(args)
    if args.controller in ("lateral", "all"):
        lateral_main(args)


if __name__ == "__main__":
    main()
