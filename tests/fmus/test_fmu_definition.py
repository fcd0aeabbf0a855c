"""The built FMUs agree with the single definition of each plant (fmus/<Name>/model.yaml), and the
declared dependencies (ModelStructure) are exact, checked numerically on the binaries."""

from __future__ import annotations

import re
import zipfile

import pytest
from fmpy import read_model_description
from fmu_driver import ALL_FMUS, CONTINUOUS_FMUS, Plant

from cosim.fmubuild import default_source_dir, load_definition
from cosim.fmubuild.units import UNITS

# The public interface: names and value references the orchestrator and scenarios rely on.
PUBLIC = {
    "VehicleLongitudinal": {
        "u": 1, "theta": 2, "s": 3, "v": 10, "x": 11, "a": 12, "m": 20, "Cd": 21, "rho": 22, "Af": 23,
        "Cr": 24, "g": 25, "k_beta": 26, "v_eps": 27, "v0": 28, "x0": 29, "integrator_step": 30,
    },
    "BicycleLateral": {
        "delta": 1, "y": 10, "ydot": 11, "psi": 12, "psidot": 13, "X": 14, "Y": 15, "vx": 20, "m": 21,
        "Iz": 22, "lf": 23, "lr": 24, "Cf": 25, "Cr": 26, "y0": 27, "ydot0": 28, "psi0": 29, "psidot0": 30,
        "X0": 31, "Y0": 32, "integrator_step": 33,
    },
    "StepperActuator": {
        "delta_cmd": 1, "tau_load": 2, "delta": 10, "step_angle": 20, "gear_ratio": 21, "microsteps": 22,
        "max_step_rate": 23, "delta0": 24, "tau_pullout": 25, "q": 30,
    },
    "VehicleLongitudinalWheel": {
        "u": 1, "theta": 2, "s": 3, "mu": 4, "v": 10, "x": 11, "a": 12, "slip": 13, "omega": 14, "Fx": 15,
        "u_act": 16, "m": 20, "Cd": 21, "rho": 22, "Af": 23, "Cr": 24, "g": 25, "v_eps": 27, "v0": 28, "x0": 29,
        "integrator_step": 30, "R": 31, "J_w": 32, "tau_act": 33, "c1": 34, "c2": 35, "c3": 36, "eps": 37,
        "u_act0": 38, "vslip0": 39, "vw": 50,
    },
    "BicycleNonlinear": {
        "delta": 1, "y": 10, "ydot": 11, "psi": 12, "psidot": 13, "X": 14, "Y": 15, "vx": 20, "m": 21,
        "Iz": 22, "lf": 23, "lr": 24, "Cf": 25, "Cr": 26, "y0": 27, "ydot0": 28, "psi0": 29, "psidot0": 30,
        "X0": 31, "Y0": 32, "integrator_step": 33, "mu": 34, "C": 35, "E": 36, "g": 37, "vy": 50,
        "alpha_f": 51, "alpha_r": 52, "Fyf": 53, "Fyr": 54,
    },
}
# Direct feedthrough (output -> inputs it depends on at the same instant): the orchestrator's
# algebraic-loop detection relies on exactly this.
FEEDTHROUGH = {
    "VehicleLongitudinal": {"v": set(), "x": set(), "a": {"u", "theta", "s"}},
    "BicycleLateral": {name: set() for name in ("y", "ydot", "psi", "psidot", "X", "Y")},
    "StepperActuator": {"delta": set()},
    "VehicleLongitudinalWheel": {"v": set(), "x": set(), "a": {"theta", "mu"}, "slip": set(), "omega": set(),
                                 "Fx": {"theta", "mu"}, "u_act": set()},
    "BicycleNonlinear": {**{name: set() for name in ("y", "ydot", "psi", "psidot", "X", "Y", "vy", "alpha_r", "Fyr")},
                         "alpha_f": {"delta"}, "Fyf": {"delta"}},
}


def definition(stem: str):
    return load_definition(default_source_dir() / stem.removesuffix("-fmi3") / "model.yaml")


@pytest.mark.parametrize("stem", ALL_FMUS)
def test_public_interface_is_stable(built_fmus, stem):
    md = read_model_description(str(built_fmus[stem]))
    vrs = {v.name: v.valueReference for v in md.modelVariables}
    assert {name: vrs.get(name) for name in PUBLIC[stem.removesuffix("-fmi3")]} == PUBLIC[stem.removesuffix("-fmi3")]
    fmi3 = stem.endswith("-fmi3")
    assert (md.modelExchange is not None) == (stem.removesuffix("-fmi3") != "StepperActuator")
    for interface in filter(None, (md.modelExchange, md.coSimulation)):
        assert interface.canGetAndSetFMUstate and interface.canSerializeFMUstate
    assert md.coSimulation.canHandleVariableCommunicationStepSize
    if fmi3:
        assert not md.coSimulation.hasEventMode


@pytest.mark.parametrize("stem", ALL_FMUS)
def test_model_description_agrees_with_the_definition(built_fmus, stem):
    d = definition(stem)
    md = read_model_description(str(built_fmus[stem]))
    fmi3 = stem.endswith("-fmi3")
    assert md.modelName == d.name and md.guid == d.instantiation_token and md.description == d.description
    assert sorted(v.name for v in md.modelVariables) == sorted(v.name for v in d.variables)
    by_name = {v.name: v for v in md.modelVariables}
    for v in d.variables:
        x = by_name[v.name]
        expected_type = v.type if fmi3 else v.info.fmi2  # the definition names FMI 3.0 types
        assert (x.valueReference, x.causality, x.variability, x.type) == (v.vr, v.causality, v.variability, expected_type), v.name
        assert x.initial == (v.initial if v.causality != "input" else "exact") or (v.initial is None and x.initial is None), v.name
        assert x.description == (v.description or None), v.name
        start = None if x.start is None else (int(x.start) if v.info.kind == "integer" else float(x.start))
        assert start == v.start, v.name
        unit = x.unit if x.unit is not None else (x.declaredType.unit if x.declaredType else None)
        assert unit == v.unit and x.displayUnit == v.display_unit, v.name
        assert (x.declaredType.name if x.declaredType else None) == v.quantity, v.name
        low = v.min if v.min is not None or v.info.kind != "float" else v.greater_than  # a strict bound as min
        assert (None if x.min is None else float(x.min), None if x.max is None else float(x.max)) == (low, v.max)
        assert (x.derivative.name if x.derivative else None) == v.derivative_of, v.name
    e = md.defaultExperiment
    assert (float(e.startTime), float(e.stopTime), float(e.stepSize)) == (
        d.default_experiment.start_time, d.default_experiment.stop_time, d.default_experiment.step_size)


@pytest.mark.parametrize("stem", ALL_FMUS)
def test_unit_definitions_are_the_si_decompositions(built_fmus, stem):
    md = read_model_description(str(built_fmus[stem]))
    defined = {u.name: u for u in md.unitDefinitions}
    assert set(defined) == {v.unit for v in definition(stem).variables if v.unit}
    for name, unit in defined.items():
        exponents = {k: getattr(unit.baseUnit, k) for k in ("kg", "m", "s", "A", "K", "mol", "cd", "rad")}
        assert {k: e for k, e in exponents.items() if e} == UNITS[name].base, name
        assert {du.name: float(du.factor) for du in unit.displayUnits} == {
            du.name: du.factor for du in UNITS[name].display_units.values()}


@pytest.mark.parametrize("stem", ALL_FMUS)
def test_model_structure_agrees_with_the_definition(built_fmus, stem):
    d = definition(stem)
    md = read_model_description(str(built_fmus[stem]))

    def listed(unknowns):
        return {u.variable.name: sorted(dep.name for dep in u.dependencies) for u in unknowns}

    assert listed(md.outputs) == {v.name: sorted(v.depends) for v in d.outputs}
    assert listed(md.derivatives) == {v.name: sorted(v.depends) for v in d.derivatives}
    assert listed(md.initialUnknowns) == {v.name: sorted(d.initial_dependencies(v)) for v in d.initial_unknowns}
    # the state vector order is the order of the derivatives
    assert [u.variable.derivative.name for u in md.derivatives] == [s.name for s in d.states]
    inputs = {v.name for v in md.modelVariables if v.causality == "input"}
    feedthrough = {name: set(deps) & inputs for name, deps in listed(md.outputs).items()}
    assert feedthrough == FEEDTHROUGH[stem.removesuffix("-fmi3")]


@pytest.mark.parametrize("stem", ALL_FMUS)
def test_generated_c_header_and_table_agree_with_the_definition(built_fmus, stem):
    d = definition(stem)
    with zipfile.ZipFile(built_fmus[stem]) as zf:
        header = zf.read("sources/variables.h").decode()
        table = zf.read("sources/variables.c").decode()
    vrs = {m[1]: int(m[2]) for m in re.finditer(r"#define VR_(\w+) (\d+)", header)}
    assert vrs == {v.c_name: v.vr for v in d.variables}
    assert f'#define INSTANTIATION_TOKEN "{d.instantiation_token}"' in header
    assert f"#define MODEL_NX {len(d.states)}" in header
    fields = re.findall(r"^    (?:double|int|int32_t) (\w+);", header, re.M)
    assert fields == [v.c_name for v in d.variables if v.causality != "independent"]
    starts = {m[1]: float(m[2]) for m in re.finditer(r"m->(\w+) = ([-+0-9.eE]+);", table)}
    assert starts == {v.c_name: float(v.start) for v in d.variables if v.start is not None}
    rows = re.findall(r'\{"([^"]+)", (\d+)u,', table)
    assert [(name, int(vr)) for name, vr in rows] == [(v.name, v.vr) for v in d.variables]


def test_instantiation_token_follows_the_definition():
    from dataclasses import replace

    d = definition("VehicleLongitudinal")
    assert d.instantiation_token == definition("VehicleLongitudinal").instantiation_token
    assert re.fullmatch(r"\{[0-9a-f]{8}-[0-9a-f]{4}-4[0-9a-f]{3}-[89ab][0-9a-f]{3}-[0-9a-f]{12}\}", d.instantiation_token)
    changed = replace(d, variables=tuple(replace(v, vr=99) if v.name == "a" else v for v in d.variables))
    assert changed.instantiation_token != d.instantiation_token
    tokens = {definition(p).instantiation_token for p in PUBLIC}
    assert len(tokens) == len(PUBLIC)


BAD_DEFINITIONS = [  # (edit of VehicleLongitudinal/model.yaml, the problem listed)
    (("    start: 0.30\n", "    start: .nan\n"), "variables[7] (Cd): start must be finite, not nan"),
    (("    start: 0.30\n", "    start: 0.30\n    max: .inf\n"), "variables[7] (Cd): max must be finite, not inf"),
    (("    min: 0\n    description: Aerodynamic", "    min: -.inf\n    description: Aerodynamic"),
     "variables[7] (Cd): min must be finite, not -inf"),
    (("vr: 30}", "vr: abc}"), "integrator.vr must be an integer in 1..4294967295 (0 is time), not 'abc'"),
    (("vr: 30}", "vr: 30.7}"), "integrator.vr must be an integer in 1..4294967295 (0 is time), not 30.7"),
    (("step: 1.0e-3,", "step: .inf,"), "integrator.step must be a finite number > 0, not inf"),
    (("    depends: [x]\n", "    depends: 5\n"), "variables[4] (x): depends must be a list of variable names, not 5"),
    (("    depends: [x]\n", "    depends: x\n"), "variables[4] (x): depends must be a list of variable names, not 'x'"),
    (("stop_time: 20", "stop_time: abc"), "default_experiment.stop_time must be a finite number, not 'abc'"),
    (("stop_time: 20", "stop_time: .inf"), "default_experiment.stop_time must be a finite number, not inf"),
    (("step_size: 0.01", "step_size: true"), "default_experiment.step_size must be a finite number, not True"),
    (("step_size: 0.01", "step_size: 0"), "default_experiment.step_size must be > 0, not 0"),
    (("stop_time: 20", "stop_time: -1"), "default_experiment.stop_time (-1) must be after start_time (0)"),
    (("step_size: 0.01}", "step_size: 0.01, stop: 3}"), "default_experiment: unknown key 'stop'"),
    (("  - name: s\n", "  - name: int\n"), "variables[2]: invalid or reserved name 'int'"),
    (("  - name: s\n", "  - name: s)\n"), "variables[2]: invalid or reserved name 's)'"),
]


@pytest.mark.parametrize("edit,problem", BAD_DEFINITIONS, ids=[p.split(":")[0] + "-" + e[1].strip()[:12]
                                                              for e, p in BAD_DEFINITIONS])
def test_bad_values_in_a_definition_are_listed_problems(tmp_path, edit, problem):
    from cosim.errors import FMUBuildError

    source = default_source_dir() / "VehicleLongitudinal" / "model.yaml"
    text = source.read_text()
    assert edit[0] in text
    path = tmp_path / "model.yaml"
    path.write_text(text.replace(edit[0], edit[1], 1))
    with pytest.raises(FMUBuildError) as info:  # never a ValueError / TypeError or a compiler error
        load_definition(path)
    assert problem in str(info.value)
    assert "problem(s) in the plant definition" in str(info.value)


# ---- the dependencies are exact: perturb each known, see which unknowns change -----------------

GENERIC_POINT = {  # away from special points (v = 0, s = 0, psi = 0) and from tanh(v/v_eps) = 1.0
    "VehicleLongitudinal": {"v0": 0.08, "x0": 2.0, "u": 0.7, "theta": 0.05, "s": 0.3},
    "BicycleLateral": {"delta": 0.02, "y0": 0.5, "ydot0": 0.2, "psi0": 0.3, "psidot0": 0.1, "X0": 1.0, "Y0": 2.0},
    "StepperActuator": {"delta0": 0.1, "delta_cmd": 0.2, "tau_load": 0.1},
    # slow (tanh(v/v_eps), tanh(R omega/v_eps) not saturated), braking (u_act < 0), off free rolling
    "VehicleLongitudinalWheel": {"v0": 0.08, "x0": 2.0, "vslip0": 0.05, "u_act0": -0.7, "u": 0.7, "theta": 0.05,
                                 "s": 0.3, "mu": 0.8},
    "BicycleNonlinear": {"delta": 0.02, "y0": 0.5, "ydot0": 0.2, "psi0": 0.3, "psidot0": 0.1, "X0": 1.0, "Y0": 2.0},
}


def _bumped(value):
    return value + 1 if isinstance(value, int) else value + 1e-3 * max(1.0, abs(value))


@pytest.mark.parametrize("stem", CONTINUOUS_FMUS)
def test_continuous_time_dependencies_are_exact(built_fmus, stem):
    """Model Exchange: output / derivative k changes when input or state j changes iff j is listed."""
    d = definition(stem)
    start = GENERIC_POINT[d.name]
    unknowns = [v.name for v in (*d.outputs, *d.derivatives)]
    states = [s.name for s in d.states]
    with Plant(built_fmus[stem], "ModelExchange") as plant:
        plant.initialize(**start)
        x0 = plant.get_states()
        base = plant.get(*unknowns)
        found = {name: set() for name in unknowns}
        for known in [v.name for v in d.variables if v.causality == "input"] + states:
            if known in states:
                x = x0.copy()
                x[states.index(known)] += 1e-3
                plant.set_states(x)
            else:
                value = plant.get(known)[0]
                plant.set(**{known: _bumped(value)})
            for name, a, b in zip(unknowns, base, plant.get(*unknowns)):
                if a != b:
                    found[name].add(known)
            plant.set_states(x0)
            if known not in states:
                plant.set(**{known: value})
        assert plant.get(*unknowns) == base
    assert found == {v.name: set(v.depends) for v in (*d.outputs, *d.derivatives)}


@pytest.mark.parametrize("stem", ALL_FMUS)
def test_initial_dependencies_are_exact(built_fmus, stem):
    """Initialization Mode: initial unknown k changes when parameter or input j changes iff listed."""
    d = definition(stem)
    knowns = [v.name for v in d.variables if v.causality == "input" or
              (v.causality == "parameter" and v.initial == "exact")]
    unknowns = [v.name for v in d.initial_unknowns]

    def initial_values(**extra):
        with Plant(built_fmus[stem]) as plant:
            plant.set(**{**GENERIC_POINT[d.name], **extra})
            plant.enter_initialization()
            return plant.get(*unknowns)

    base = initial_values()
    found = {name: set() for name in unknowns}
    defaults = {v.name: v.start for v in d.variables}
    for known in knowns:
        value = GENERIC_POINT[d.name].get(known, defaults[known])
        for name, a, b in zip(unknowns, base, initial_values(**{known: _bumped(value)})):
            if a != b:
                found[name].add(known)
    assert found == {v.name: set(d.initial_dependencies(v)) for v in d.initial_unknowns}


@pytest.mark.parametrize("stem", ["StepperActuator", "StepperActuator-fmi3"])
def test_stepper_output_has_no_direct_feedthrough(built_fmus, stem):
    """Setting the inputs at a communication point does not change delta until the next doStep."""
    with Plant(built_fmus[stem]) as plant:
        plant.initialize()
        before = plant.get("delta")
        plant.set(delta_cmd=0.3, tau_load=0.0)
        assert plant.get("delta") == before
        plant.do_step(0.0, 0.01)
        assert plant.get("delta") != before
