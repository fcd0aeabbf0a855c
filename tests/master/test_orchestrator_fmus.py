"""The orchestrator on the project's real FMUs: equality with a plain fmpy loop, FMI 2 vs 3."""

import textwrap

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

from cosim.runner import run_system
from cosim.scenario import parse_run_text
from cosim.system import build_system

STEPS, H, PER_SECOND = 400, 0.01, 100  # communication points k / 100: the float nearest k * 0.01


def delta_cmd(t):
    """A commanded steering angle: a ramp, a hold and a sine [rad]."""
    return 0.05 * min(t, 1.0) + 0.02 * np.sin(3.0 * t)


def chain_yaml(stepper, bicycle, algorithm="gauss-seidel"):
    times = [round(k * H, 10) for k in range(STEPS + 1)]
    return textwrap.dedent(f"""\
        time: {{start: 0, stop: {STEPS * H}, step: {H}}}
        algorithm: {algorithm}
        participants:
          cmd:
            source:
              delta_cmd: {{profile: piecewise_linear, unit: rad, times: {times}, values: {[float(delta_cmd(t)) for t in times]}}}
          actuator: {{fmu: "{stepper}", role: steering_actuator, parameters: {{gear_ratio: 5.0, microsteps: 4}}}}
          plant: {{fmu: "{bicycle}", role: lateral_plant, parameters: {{vx: 15.0}}}}
        connections:
          - {{from: cmd.delta_cmd, to: actuator.delta_cmd}}
          - {{from: actuator.delta, to: plant.delta}}
        record: [actuator.delta, plant.y, plant.psi, plant.X, plant.Y]
        """)


def plain_fmpy_loop(stepper, bicycle):
    """The same chain by hand: each step sets inputs from the values at t_k, then steps both."""
    slaves, vrs = [], []
    for path, start in ((stepper, {"gear_ratio": 5.0, "microsteps": 4}), (bicycle, {"vx": 15.0})):
        md = read_model_description(str(path))
        vr = {v.name: v.valueReference for v in md.modelVariables}
        from fmpy import extract

        cls = FMU2Slave if md.fmiVersion.startswith("2") else FMU3Slave
        slave = cls(guid=md.guid or md.instantiationToken, unzipDirectory=extract(str(path)),
                    modelIdentifier=md.coSimulation.modelIdentifier)
        slave.instantiate()
        if cls is FMU2Slave:
            slave.setupExperiment(startTime=0.0)
        setters = {"Integer": slave.setInteger if cls is FMU2Slave else slave.setInt32,
                   "Real": slave.setReal if cls is FMU2Slave else slave.setFloat64}
        for name, value in start.items():
            kind = next(v.type for v in md.modelVariables if v.name == name)
            setters["Integer" if kind in ("Integer", "Int32") else "Real"]([vr[name]], [value])
        slave.enterInitializationMode()
        slave.exitInitializationMode()
        slaves.append(slave)
        vrs.append(vr)
    (act, plant), (avr, pvr) = slaves, vrs
    fmi2 = isinstance(act, FMU2Slave)
    get = (lambda s, v: s.getReal(v)) if fmi2 else (lambda s, v: s.getFloat64(v))
    put = (lambda s, v, x: s.setReal(v, x)) if fmi2 else (lambda s, v, x: s.setFloat64(v, x))
    rows = []
    names = ["y", "psi", "X", "Y"]

    def record(t):
        rows.append([t, *get(act, [avr["delta"]]), *get(plant, [pvr[n] for n in names])])

    record(0.0)
    for k in range(STEPS):
        t = k / PER_SECOND
        h = (k + 1) / PER_SECOND - t  # the step between two grid points, as fmpy and cosim pass it
        delta = get(act, [avr["delta"]])
        put(act, [avr["delta_cmd"]], [delta_cmd(t)])
        put(plant, [pvr["delta"]], delta)
        act.doStep(t, h)
        plant.doStep(t, h)
        record((k + 1) / PER_SECOND)
    for s in slaves:
        s.terminate()
        s.freeInstance()
    return np.array(rows)


def run_chain(built_fmus, suffix="", algorithm="gauss-seidel"):
    text = chain_yaml(built_fmus["StepperActuator" + suffix], built_fmus["BicycleLateral" + suffix], algorithm)
    result = run_system(build_system(parse_run_text(text, "chain.yaml")))
    assert result.ok, result.error
    return result.frame


@pytest.mark.parametrize("suffix", ["", "-fmi3"])
@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_orchestrator_equals_a_plain_fmpy_loop(built_fmus, suffix, algorithm):
    frame = run_chain(built_fmus, suffix, algorithm)
    reference = plain_fmpy_loop(built_fmus["StepperActuator" + suffix], built_fmus["BicycleLateral" + suffix])
    np.testing.assert_array_equal(frame["time"].to_numpy(), reference[:, 0])
    columns = ["actuator.delta", "plant.y", "plant.psi", "plant.X", "plant.Y"]
    np.testing.assert_array_equal(frame[columns].to_numpy(), reference[:, 1:])
    assert np.abs(frame["plant.y"]).max() > 0.05  # the chain really did something


def test_fmi2_and_fmi3_variants_give_the_same_results(built_fmus):
    fmi2 = run_chain(built_fmus, "")
    fmi3 = run_chain(built_fmus, "-fmi3")
    np.testing.assert_array_equal(fmi2.to_numpy(), fmi3.to_numpy())
