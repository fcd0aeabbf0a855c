"""The Modelica twins in ``modelica/CosimPlants`` state the same plants as the C FMUs.

Three checks, all with rumoca (the Modelica compiler on PyPI):

* every ``.mo`` file parses and validates;
* each twin declares the FMU's interface: the same inputs, outputs and parameters with the same
  causality, unit, display unit, quantity, description and parameter default (read from the
  built FMU's modelDescription.xml);
* each twin, simulated by rumoca with constant inputs, follows the FMU's trajectory for several
  parameter sets: the FMI 2.0 FMU as Model Exchange under CVode and the FMI 3.0 FMU as
  Co-Simulation (RK4 with a small ``integrator_step``), see ``CONTINUOUS_TOLERANCE``; the discrete
  stepper exactly, step for step.

rumoca 0.10 cannot drive a model's inputs (``simulate(inputs=...)`` raises "time-varying inputs=
are a fast-follower"), so each twin is simulated through its ``CosimPlants.Examples`` wrapper,
which binds the inputs to parameters ``<input>_const``. See ``modelica/README.md``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
from interop_reference import Instance, run_fmpy, uniform_grid
from project import ROOT, require_module

MODELICA = ROOT / "modelica"
PACKAGE = "CosimPlants"
MO_FILES = sorted(MODELICA.rglob("*.mo"))
PLANTS = ("VehicleLongitudinal", "BicycleLateral", "StepperActuator")
EXAMPLE = {
    "VehicleLongitudinal": "VehicleLongitudinalConstantInputs",
    "BicycleLateral": "BicycleLateralConstantInput",
    "StepperActuator": "StepperActuatorConstantInput",
}
SIGNALS = {
    "VehicleLongitudinal": ("v", "x", "a"),
    "BicycleLateral": ("y", "ydot", "psi", "psidot", "X", "Y"),
    # the stepper's discrete states too: the twin must take the same steps, not just end alike
    "StepperActuator": ("delta", "steps", "lost_steps", "step_budget"),
}

# FMU variables without a twin counterpart: the internal RK4 step of the Co-Simulation interface
# (a Modelica tool picks its own solver) and the independent variable.
FMU_ONLY = {"integrator_step", "time"}
# Twin parameters without an FMU counterpart: the stepper's communication step (the FMU gets it
# from doStep) and its initial step count (computed in the FMU's initialization).
TWIN_ONLY = {"StepperActuator": {"h", "steps0"}}
# Intentionally different descriptions (a Modelica parameter is not changed during a run).
DESCRIPTION_DIFFERS = {("BicycleLateral", "vx")}

# Solver settings. rumoca's default tolerances leave errors of ~4e-7 here; these are tight.
TWIN_SOLVER = {"solver": "rk-like", "rtol": 1e-10, "atol": 1e-12}
CVODE_RTOL = 1e-10
RK4_STEP = 1e-4  # integrator_step of the CS runs: RK4 error ~ h^4, far below the tolerance

# Allowed |twin - FMU| relative to max(1, max |FMU signal|), for the continuous plants. All three
# integrations are converged far below it: measured over CASES, the twin (rk-like, rtol 1e-10)
# differs from Model Exchange under CVode (rtol 1e-10) by <= 5e-9 and from Co-Simulation with
# RK4 at 1e-4 s by <= 7e-11. A modelling difference is much larger: g = 9.80665 instead of 9.81
# moves the vehicle's x by 7e-4, a 0.1 % larger Iz moves the bicycle's psi by 5e-6
# (test_tolerance_detects_a_small_model_difference checks > 10x the tolerance). 1e-7 sits 20x
# above the solver noise and 50x below the smallest of those.
CONTINUOUS_TOLERANCE = 1e-7


@dataclass(frozen=True)
class Case:
    """Constant inputs and (non-default) parameters of one twin-versus-FMU comparison."""

    plant: str
    name: str
    inputs: dict[str, float]
    params: dict[str, float | int] = field(default_factory=dict)
    t_end: float = 10.0
    dt: float = 0.01

    @property
    def id(self) -> str:
        return f"{self.plant}-{self.name}"


CASES = (
    Case("VehicleLongitudinal", "defaults", {"u": 1.0, "theta": 0.05, "s": 0.2}),
    Case(
        "VehicleLongitudinal",
        "heavy-icy-downhill",
        {"u": 0.5, "theta": -0.08, "s": 0.9},
        {"m": 2000.0, "Cd": 0.35, "Af": 2.5, "k_beta": 1.5, "v0": 5.0, "x0": 2.0},
    ),
    Case(
        "VehicleLongitudinal",
        "braking-through-zero",
        {"u": -2.5, "theta": 0.0, "s": -0.3},
        {"v0": 8.0, "v_eps": 0.2, "Cr": 0.02, "rho": 1.1},
    ),
    Case("BicycleLateral", "defaults", {"delta": 0.02}),
    Case(
        "BicycleLateral",
        "fast-offset-start",
        {"delta": -0.01},
        {"vx": 25.0, "psi0": 0.1, "ydot0": 0.3, "psidot0": -0.05, "y0": 0.5, "X0": 3.0, "Y0": 1.0},
    ),
    # paper 2's small model car at 1 m/s (controllers.md: F1TENTH-like, axle stiffness ~94/101)
    Case(
        "BicycleLateral",
        "small-car-1mps",
        {"delta": 0.2},
        {"vx": 1.0, "m": 3.74, "Iz": 0.04712, "lf": 0.15875, "lr": 0.17145, "Cf": 47.0, "Cr": 50.5},
    ),
    Case("StepperActuator", "defaults", {"delta_cmd": 0.2}, t_end=2.0),
    Case(
        "StepperActuator",
        "coarse-fractional-rate",
        {"delta_cmd": -0.3},
        {"gear_ratio": 5.0, "microsteps": 4, "max_step_rate": 450.0, "delta0": 0.01},
        t_end=2.0,
    ),
    Case(
        "StepperActuator",
        "overloaded",
        {"delta_cmd": 0.1, "tau_load": 0.5},
        {"tau_pullout": 0.4, "max_step_rate": 730.0, "step_angle": 0.0157079632679},
        t_end=1.0,
    ),
    # the counter at its bound 1e9 after two steps, every step lost: lost_steps = 1e9 in both twins
    Case(
        "StepperActuator",
        "full-range-overloaded",
        {"delta_cmd": 1.0e6, "tau_load": 0.5},
        {"max_step_rate": 5.0e10},
        t_end=0.1,
    ),
)


def _rumoca():
    return require_module("rumoca", "the Modelica twin tests need rumoca")


def _load(rm, model: str, path: Path):
    # A fresh Session per load: a Session remembers the classes it has resolved, and loading a
    # second file of the same package into it fails with "Duplicate class ... non-identical".
    return rm.Session(roots=[str(MODELICA)]).load(str(path), model=model)


def simulate_twin(case: Case, overrides: dict[str, float] | None = None) -> dict[str, np.ndarray]:
    """Simulate the twin of ``case`` with rumoca; each signal on the grid ``k*dt``, k = 0..N.

    At an event instant rumoca returns two samples (before and after the event); the grid value
    is the one after it, as an FMU reports after doStep.
    """
    rm = _rumoca()
    example = EXAMPLE[case.plant]
    model = _load(
        rm, f"{PACKAGE}.Examples.{example}", MODELICA / PACKAGE / "Examples" / f"{example}.mo"
    )
    params = {f"{name}_const": value for name, value in case.inputs.items()}
    params |= {f"plant.{name}": float(value) for name, value in case.params.items()}
    if case.plant == "StepperActuator":
        params["plant.h"] = case.dt
    params |= overrides or {}
    result = model.simulate(
        t=(0.0, case.t_end), dt=case.dt, params=params, config=rm.SimConfig(**TWIN_SOLVER)
    )
    n = round(case.t_end / case.dt)
    grid = np.arange(n + 1) * case.dt
    index = np.searchsorted(result.time, grid + 1e-9 * case.dt, side="right") - 1
    assert np.allclose(result.time[index], grid, rtol=0, atol=1e-9), "rumoca skipped grid points"
    return {name: np.asarray(result[f"plant.{name}"])[index] for name in SIGNALS[case.plant]}


def simulate_fmu(case: Case, fmu: Path, interface: str) -> dict[str, np.ndarray]:
    """The FMU's trajectory of ``case`` on the grid ``k*dt``, k = 0..N (k = 1..N for ``cs``)."""
    starts = {**case.inputs, **case.params}
    if interface == "me":
        import fmpy

        result = fmpy.simulate_fmu(
            str(fmu),
            fmi_type="ModelExchange",
            solver="CVode",
            relative_tolerance=CVODE_RTOL,
            stop_time=case.t_end,
            output_interval=case.dt,
            start_values=starts,
            output=list(SIGNALS[case.plant]),
        )
        return {name: result[name] for name in SIGNALS[case.plant]}
    if case.plant != "StepperActuator":
        starts["integrator_step"] = RK4_STEP
    # A plain doStep loop with h = dt exactly: fmpy.simulate_fmu passes h = t_{k+1} - t_k, which
    # differs from dt in the last bits, and the stepper FMU is sensitive to that (see
    # docs/interop.md, "Known issues"), while the twin uses h = dt.
    n = round(case.t_end / case.dt)
    record = {case.plant: SIGNALS[case.plant]}
    runs = run_fmpy([Instance(case.plant, fmu, starts)], [], record, uniform_grid(case.dt, n))
    return {name: runs[case.plant, name] for name in SIGNALS[case.plant]}


# ---- parsing and interface -----------------------------------------------------------------


@pytest.mark.parametrize("path", MO_FILES, ids=lambda p: str(p.relative_to(MODELICA)))
def test_mo_file_parses_and_validates(path: Path) -> None:
    rm = _rumoca()
    problems = [d for d in rm.validate(str(path)) if d.level == "error"]
    assert not problems, "\n".join(f"{d.file}:{d.line}: {d.message}" for d in problems)


def test_every_plant_has_a_twin_and_an_example() -> None:
    assert len(MO_FILES) >= 2 * len(PLANTS)
    for plant in PLANTS:
        assert (MODELICA / PACKAGE / f"{plant}.mo").is_file()
        assert (MODELICA / PACKAGE / "Examples" / f"{EXAMPLE[plant]}.mo").is_file()


def _twin_variables(plant: str) -> tuple[dict[str, dict], dict[str, float | None]]:
    """The twin's public variables (flattened by rumoca) and its parameter values."""
    rm = _rumoca()
    model = _load(rm, f"{PACKAGE}.{plant}", MODELICA / PACKAGE / f"{plant}.mo")
    variables = {
        name: var
        for name, var in model.to_dict("flat")["variables"].items()
        if not var["is_protected"]
    }
    return variables, {p.name: p.value for p in model.parameters}


def _causality(var: dict) -> str:
    causality = var["causality"]
    if isinstance(causality, dict):  # {"Input": {...token...}}
        causality = next(iter(causality))
    variability = var["variability"]
    if isinstance(variability, dict):
        variability = next(iter(variability))
    if causality in ("Input", "Output"):
        return causality.lower()
    return "parameter" if variability in ("Parameter", "Constant") else "local"


@pytest.mark.parametrize("plant", PLANTS)
def test_twin_interface_matches_the_fmu(built_fmus: dict[str, Path], plant: str) -> None:
    import fmpy

    md = fmpy.read_model_description(str(built_fmus[plant]))
    fmu_vars = {
        v.name: v for v in md.modelVariables if v.name not in FMU_ONLY and "der(" not in v.name
    }
    twin_vars, twin_values = _twin_variables(plant)
    problems = []
    for name, v in fmu_vars.items():
        twin = twin_vars.get(name)
        if twin is None:
            problems.append(f"{name}: missing in the twin")
            continue
        expected_causality = "parameter" if v.causality == "calculatedParameter" else v.causality
        declared = v.declaredType
        expected = {
            "causality": expected_causality,
            "unit": v.unit or (declared.unit if declared else None),
            "display_unit": v.displayUnit or (declared.displayUnit if declared else None),
            "quantity": v.quantity or (declared.quantity if declared else None),
            "description": v.description,
        }
        actual = {
            "causality": _causality(twin),
            "unit": twin["unit"],
            "display_unit": twin["display_unit"],
            "quantity": twin["quantity"],
            "description": twin["description"],
        }
        if (plant, name) in DESCRIPTION_DIFFERS:
            del expected["description"], actual["description"]
        for key, value in expected.items():
            if value != actual[key]:
                problems.append(f"{name}.{key}: FMU {value!r}, twin {actual[key]!r}")
        if v.causality == "parameter" and float(v.start) != twin_values.get(name):
            problems.append(f"{name}: FMU default {v.start}, twin {twin_values.get(name)}")
    extra = set(twin_vars) - set(fmu_vars) - TWIN_ONLY.get(plant, set())
    problems += [f"{name}: in the twin but not in the FMU" for name in sorted(extra)]
    assert not problems, f"{plant}:\n" + "\n".join(problems)


# ---- trajectories ---------------------------------------------------------------------------


def _variants(case: Case) -> list[tuple[str, str]]:
    """(FMU file stem, interface) pairs to compare ``case`` with."""
    if case.plant == "StepperActuator":  # Co-Simulation only
        return [(case.plant, "cs"), (f"{case.plant}-fmi3", "cs")]
    return [(case.plant, "me"), (f"{case.plant}-fmi3", "cs")]


PAIRS = [(case, stem, interface) for case in CASES for stem, interface in _variants(case)]


@pytest.mark.parametrize("case,stem,interface", PAIRS, ids=[f"{c.id}-{s}-{i}" for c, s, i in PAIRS])
def test_twin_follows_the_fmu(
    built_fmus: dict[str, Path], case: Case, stem: str, interface: str
) -> None:
    twin = simulate_twin(case)
    fmu = simulate_fmu(case, built_fmus[stem], interface)
    for name, reference in fmu.items():
        actual = twin[name] if interface == "me" else twin[name][1:]  # cs: after each step
        if case.plant == "StepperActuator":
            np.testing.assert_allclose(actual, reference, rtol=0, atol=1e-12, err_msg=name)
            continue
        error = np.abs(actual - reference).max() / max(1.0, np.abs(reference).max())
        assert error <= CONTINUOUS_TOLERANCE, f"{name}: relative difference {error:.2e}"
    # Not a trivial run: something moved.
    moving = "steps" if case.plant == "StepperActuator" else SIGNALS[case.plant][0]
    assert np.ptp(fmu[moving]) > 0


@pytest.mark.parametrize(
    "case,override,signal",
    [
        (CASES[0], {"plant.g": 9.80665}, "x"),
        (CASES[3], {"plant.Iz": 2875.0 * 1.001}, "psi"),
    ],
    ids=["vehicle-g", "bicycle-Iz"],
)
def test_tolerance_detects_a_small_model_difference(
    built_fmus: dict[str, Path], case: Case, override: dict[str, float], signal: str
) -> None:
    twin = simulate_twin(case, overrides=override)
    reference = simulate_fmu(case, built_fmus[case.plant], "me")[signal]
    error = np.abs(twin[signal] - reference).max() / max(1.0, np.abs(reference).max())
    assert error > 10 * CONTINUOUS_TOLERANCE
