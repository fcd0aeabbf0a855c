"""The FMI behaviour of the built FMUs through fmpy's FMU2Slave / FMU3Slave / FMU2Model / FMU3Model:
FMU state save / restore / serialisation, reset, parameter validation, the call sequence,
precise errors, logging, the integrator step and Model Exchange details."""

from __future__ import annotations

import math

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from fmu_driver import ALL_FMUS, CONTINUOUS_FMUS, Plant

OUTPUTS = {
    "VehicleLongitudinal": ("v", "x", "a"),
    "BicycleLateral": ("y", "ydot", "psi", "psidot", "X", "Y"),
    "StepperActuator": ("delta",),
    "VehicleLongitudinalWheel": ("v", "x", "a", "slip", "omega", "Fx", "u_act"),
    "BicycleNonlinear": ("y", "ydot", "psi", "psidot", "X", "Y", "vy", "alpha_f", "alpha_r", "Fyf", "Fyr"),
}
START = {"VehicleLongitudinal": {"v0": 5.0}, "BicycleLateral": {"psi0": 0.1}, "StepperActuator": {},
         "VehicleLongitudinalWheel": {"v0": 5.0}, "BicycleNonlinear": {"psi0": 0.1}}
STEP_STATE = {2: "StepComplete", 3: "StepMode"}


def inputs_for(stem):
    name = stem.removesuffix("-fmi3")
    if name == "VehicleLongitudinal":
        return lambda t: {"u": 1.0 + math.sin(t), "theta": 0.05 * math.cos(t), "s": 0.2 + 0.1 * t}
    if name == "VehicleLongitudinalWheel":
        return lambda t: {"u": 1.0 + math.sin(t), "theta": 0.05 * math.cos(t), "mu": 0.9 - 0.2 * t}
    if name in ("BicycleLateral", "BicycleNonlinear"):
        return lambda t: {"delta": 0.03 * math.sin(2 * t)}
    return lambda t: {"delta_cmd": 0.2 * math.sin(5 * t)}


def started(path, stem, **kwargs) -> Plant:
    return Plant(path, **kwargs).initialize(**START[stem.removesuffix("-fmi3")])


# ---- FMU state --------------------------------------------------------------------------------------

@pytest.mark.parametrize("stem", ALL_FMUS)
def test_restored_state_resimulates_identically(built_fmus, stem):
    outputs, inputs = OUTPUTS[stem.removesuffix("-fmi3")], inputs_for(stem)
    with started(built_fmus[stem], stem) as plant:
        plant.run(0.0, 0.01, 50, outputs, inputs)
        at_t1 = plant.get(*outputs)
        state = plant.fmu.getFMUState()
        first = plant.run(0.5, 0.01, 50, outputs, inputs)
        plant.fmu.setFMUState(state)
        assert plant.get(*outputs) == at_t1
        second = plant.run(0.5, 0.01, 50, outputs, inputs)
        plant.fmu.freeFMUState(state)
    assert np.array_equal(first, second)
    assert not np.array_equal(first[0], first[-1])


@pytest.mark.parametrize("stem", ALL_FMUS)
def test_serialized_state_continues_in_a_new_instance(built_fmus, stem):
    outputs, inputs = OUTPUTS[stem.removesuffix("-fmi3")], inputs_for(stem)
    with started(built_fmus[stem], stem) as plant:
        plant.run(0.0, 0.01, 30, outputs, inputs)
        state = plant.fmu.getFMUState()
        blob = plant.fmu.serializeFMUState(state)
        plant.fmu.freeFMUState(state)
        expected = plant.run(0.3, 0.01, 40, outputs, inputs)
    with Plant(built_fmus[stem]) as fresh:  # only instantiated
        restored = fresh.fmu.deserializeFMUState(blob)
        fresh.fmu.setFMUState(restored)
        fresh.fmu.freeFMUState(restored)
        again = fresh.run(0.3, 0.01, 40, outputs, inputs)
        assert fresh.fmu.serializeFMUState(fresh.fmu.getFMUState()) != blob  # it moved on
    assert np.array_equal(expected, again)


@pytest.mark.parametrize("stem", ["BicycleLateral", "VehicleLongitudinal-fmi3"])
def test_foreign_or_damaged_serialized_state_is_rejected(built_fmus, stem):
    other = "StepperActuator" + ("-fmi3" if stem.endswith("-fmi3") else "")
    with started(built_fmus[other], other) as plant:
        blob = plant.fmu.serializeFMUState(plant.fmu.getFMUState())
    with Plant(built_fmus[stem]) as plant:
        with pytest.raises(FMICallException):
            plant.fmu.deserializeFMUState(blob)
        assert "wrong size of the serialized state" in plant.text() or "does not belong to this FMU" in plant.text()
    with started(built_fmus[stem], stem) as plant:
        good = plant.fmu.serializeFMUState(plant.fmu.getFMUState())
    with Plant(built_fmus[stem]) as plant:
        with pytest.raises(FMICallException):
            plant.fmu.deserializeFMUState(b"x" * len(good))
        assert "does not belong to this FMU" in plant.text()


@pytest.mark.parametrize("stem", CONTINUOUS_FMUS)
def test_model_exchange_state_restore(built_fmus, stem):
    with Plant(built_fmus[stem], "ModelExchange") as plant:
        plant.initialize(**START[stem.removesuffix("-fmi3")])
        x0, dx0 = plant.get_states(), plant.get_derivatives()
        state = plant.fmu.getFMUState()
        plant.fmu.setTime(3.0)
        plant.set_states(x0 + 1.0)
        assert not np.array_equal(plant.get_derivatives(), dx0)
        plant.fmu.setFMUState(state)
        assert np.array_equal(plant.get_states(), x0) and np.array_equal(plant.get_derivatives(), dx0)
        # a Co-Simulation state does not fit a Model Exchange instance
        with started(built_fmus[stem], stem) as cs:
            blob = cs.fmu.serializeFMUState(cs.fmu.getFMUState())
        with pytest.raises(FMICallException):
            plant.fmu.deserializeFMUState(blob)
        assert "does not belong to this FMU" in plant.text()


@pytest.mark.parametrize("stem", ALL_FMUS)
def test_reset_reproduces_the_first_run(built_fmus, stem):
    outputs, inputs = OUTPUTS[stem.removesuffix("-fmi3")], inputs_for(stem)
    with started(built_fmus[stem], stem) as plant:
        first = plant.run(0.0, 0.01, 30, outputs, inputs)
        plant.fmu.reset()
        plant.initialize(**START[stem.removesuffix("-fmi3")])
        assert np.array_equal(plant.run(0.0, 0.01, 30, outputs, inputs), first)


# ---- parameter validation -----------------------------------------------------------------------------

BAD_PARAMETERS = [
    ("VehicleLongitudinal", "m", -1.0, "parameter m = -1 is out of range: must be > 0"),
    ("VehicleLongitudinal", "m", 0.0, "parameter m = 0 is out of range: must be > 0"),
    ("VehicleLongitudinal", "m", math.nan, "parameter m = nan is out of range: must be finite"),
    ("VehicleLongitudinal", "Cd", -0.1, "parameter Cd = -0.1 is out of range: must be >= 0"),
    ("VehicleLongitudinal", "v_eps", 0.0, "parameter v_eps = 0 is out of range: must be > 0"),
    ("VehicleLongitudinal", "integrator_step", 0.0, "parameter integrator_step = 0 is out of range: must be > 0"),
    ("BicycleLateral", "vx", 0.0, "parameter vx = 0 is out of range: must be > 0"),
    ("BicycleLateral", "vx", -3.0, "parameter vx = -3 is out of range: must be > 0"),
    ("BicycleLateral", "m", -1.0, "parameter m = -1 is out of range: must be > 0"),
    ("BicycleLateral", "Iz", 0.0, "parameter Iz = 0 is out of range: must be > 0"),
    ("BicycleLateral", "integrator_step", -1e-3, "parameter integrator_step = -0.001 is out of range: must be > 0"),
    ("StepperActuator", "step_angle", 0.0, "parameter step_angle = 0 is out of range: must be > 0"),
    ("StepperActuator", "microsteps", 0, "parameter microsteps = 0 is out of range: must be >= 1"),
    ("StepperActuator", "max_step_rate", -5.0, "parameter max_step_rate = -5 is out of range: must be > 0"),
    ("StepperActuator", "delta0", 1e9, "parameter delta0 = 1e+09 is out of range: |delta0| / q must be <= 1e+09"),
]


@pytest.mark.parametrize("suffix", ["", "-fmi3"])
@pytest.mark.parametrize("name,parameter,value,message", BAD_PARAMETERS)
def test_invalid_parameter_fails_exit_initialization(built_fmus, suffix, name, parameter, value, message):
    """ExitInitializationMode returns Error and logs a message naming the parameter and value;
    after fmiReset the instance initializes again with valid values."""
    with Plant(built_fmus[name + suffix]) as plant:
        plant.set(**{parameter: value})
        plant.enter_initialization()
        with pytest.raises(FMICallException) as info:
            plant.fmu.exitInitializationMode()
        assert info.value.status == 3  # Error
        function = "fmi3ExitInitializationMode" if suffix else "fmi2ExitInitializationMode"
        errors = [text for status, category, text in plant.messages if (status, category) == (3, "logStatusError")]
        assert len(errors) == 1 and errors[0].startswith(f"{function}: {message}"), errors
        with pytest.raises(FMICallException):  # the instance is in the Error state
            plant.do_step(0.0, 0.01)
        plant.fmu.reset()
        plant.initialize()
        plant.do_step(0.0, 0.01)


@pytest.mark.parametrize("suffix", ["", "-fmi3"])
def test_vx_is_tunable_between_steps(built_fmus, suffix):
    with Plant(built_fmus["BicycleLateral" + suffix]) as fast, Plant(built_fmus["BicycleLateral" + suffix]) as slow:
        for plant in (fast, slow):
            plant.initialize(delta=0.02)
            plant.run(0.0, 0.01, 100, ("psidot",))
        fast.set(vx=20.0)
        assert fast.get("vx") == [20.0] and fast.get("psidot") == slow.get("psidot")
        a, b = fast.run(1.0, 0.01, 100, ("psidot", "X")), slow.run(1.0, 0.01, 100, ("psidot", "X"))
        assert a[-1, 0] != b[-1, 0] and a[-1, 1] - b[-1, 1] == pytest.approx(10.0, rel=1e-2)  # X grows 10 m/s faster
        with pytest.raises(FMICallException):
            fast.set(vx=-1.0)
        fn = "fmi3SetFloat64" if suffix else "fmi2SetReal"
        assert f"{fn}: parameter vx = -1 is out of range: must be > 0" in fast.text()
        assert fast.get("vx") == [20.0]


# ---- call sequence and precise errors ---------------------------------------------------------------------

@pytest.mark.parametrize("stem", ALL_FMUS)
def test_do_step_before_initialization_is_an_illegal_call(built_fmus, stem):
    fn = "fmi3DoStep" if stem.endswith("-fmi3") else "fmi2DoStep"
    with Plant(built_fmus[stem]) as plant:
        with pytest.raises(FMICallException) as info:
            plant.do_step(0.0, 0.01)
        assert info.value.status == 3
        assert (3, "logStatusError", f"Illegal call sequence: {fn} is not allowed in state Instantiated") in plant.messages


@pytest.mark.parametrize("suffix", ["", "-fmi3"])
def test_illegal_calls_name_the_function_and_state(built_fmus, suffix):
    v = 3 if suffix else 2
    with Plant(built_fmus["VehicleLongitudinal" + suffix]) as plant:
        if v == 2:  # FMI 2.0 has no getReal before initialization
            with pytest.raises(FMICallException):
                plant.get("v")
            assert "Illegal call sequence: fmi2GetReal is not allowed in state Instantiated" in plant.text()
            plant.fmu.reset()
        plant.initialize()
        with pytest.raises(FMICallException):
            plant.fmu.exitInitializationMode()
        assert (f"Illegal call sequence: fmi{v}ExitInitializationMode is not allowed in state "
                f"{STEP_STATE[v]}") in plant.text()
        with pytest.raises(FMICallException):  # everything but getters, state restore and reset now fails
            plant.do_step(0.0, 0.01)
        assert f"Illegal call sequence: fmi{v}DoStep is not allowed in state Error" in plant.text()
        assert plant.get("v") == [0.0]


@pytest.mark.parametrize("suffix", ["", "-fmi3"])
def test_fixed_parameter_cannot_be_set_after_initialization(built_fmus, suffix):
    v = 3 if suffix else 2
    with started(built_fmus["VehicleLongitudinal" + suffix], "VehicleLongitudinal") as plant:
        with pytest.raises(FMICallException):
            plant.set(m=1000.0)
        fn = "fmi3SetFloat64" if v == 3 else "fmi2SetReal"
        assert (f"{fn}: variable m (value reference 20, causality parameter, variability fixed) cannot be set "
                f"in state {STEP_STATE[v]}") in plant.text()
    with started(built_fmus["VehicleLongitudinal" + suffix], "VehicleLongitudinal") as plant:
        with pytest.raises(FMICallException):
            plant.set(v=1.0)  # an output
        assert "variable v (value reference 10, causality output, variability continuous) cannot be set" in plant.text()
    with Plant(built_fmus["VehicleLongitudinal" + suffix]) as plant:
        with pytest.raises(FMICallException):
            plant.set(time=1.0)
        assert "variable time (value reference 0, causality independent" in plant.text()


@pytest.mark.parametrize("suffix", ["", "-fmi3"])
def test_unknown_value_reference_and_wrong_type(built_fmus, suffix):
    real, integer = ("Float64", "Int32") if suffix else ("Real", "Integer")
    with started(built_fmus["StepperActuator" + suffix], "StepperActuator") as plant:
        get_real = plant.fmu.getFloat64 if suffix else plant.fmu.getReal
        with pytest.raises(FMICallException):
            get_real([10, 999])
        assert "unknown value reference 999" in plant.text()
    with started(built_fmus["StepperActuator" + suffix], "StepperActuator") as plant:
        get_real = plant.fmu.getFloat64 if suffix else plant.fmu.getReal
        with pytest.raises(FMICallException):
            get_real([plant.vr("microsteps")])
        assert f"variable microsteps (value reference 22) is of type {integer}, not {real}" in plant.text()
    with started(built_fmus["StepperActuator" + suffix], "StepperActuator") as plant:
        with pytest.raises(FMICallException):
            plant.fmu.getBoolean([10])
        assert f"variable delta (value reference 10) is of type {real}, not Boolean" in plant.text()


def test_wrong_number_of_values_fmi3(built_fmus):
    import ctypes

    with started(built_fmus["VehicleLongitudinal-fmi3"], "VehicleLongitudinal") as plant:
        vrs = (ctypes.c_uint32 * 2)(10, 11)
        values = (ctypes.c_double * 2)()
        with pytest.raises(FMICallException):
            plant.fmu.fmi3GetFloat64(plant.fmu.component, vrs, 2, values, 1)
        assert "fmi3GetFloat64: wrong number of values: expected nValues = 2 (the sizes of the 2 variables) but got 1" in plant.text()


@pytest.mark.parametrize("stem", CONTINUOUS_FMUS)
def test_wrong_number_of_states(built_fmus, stem):
    import ctypes

    with Plant(built_fmus[stem], "ModelExchange") as plant:
        plant.initialize()
        nx = plant.nx
        with pytest.raises(FMICallException):
            plant.fmu.getContinuousStates((ctypes.c_double * (nx + 1))(), nx + 1)
        assert f"wrong number of values: expected nx = {nx} but got {nx + 1}" in plant.text()


@pytest.mark.parametrize("suffix", ["", "-fmi3"])
def test_communication_point_must_match_the_current_time(built_fmus, suffix):
    fn = "fmi3DoStep" if suffix else "fmi2DoStep"
    with started(built_fmus["BicycleLateral" + suffix], "BicycleLateral") as plant:
        plant.do_step(0.0, 0.1)
        with pytest.raises(FMICallException):
            plant.do_step(0.2, 0.1)
        assert f"{fn}: currentCommunicationPoint = 0.2 does not match the current time 0.1" in plant.text()
    with started(built_fmus["BicycleLateral" + suffix], "BicycleLateral") as plant:
        with pytest.raises(FMICallException):
            plant.do_step(0.0, 0.0)
        assert "communicationStepSize = 0 must be > 0" in plant.text()


@pytest.mark.parametrize("suffix", ["", "-fmi3"])
def test_no_step_past_stop_time(built_fmus, suffix):
    with Plant(built_fmus["StepperActuator" + suffix]) as plant:
        plant.initialize(stop_time=0.05)
        plant.run(0.0, 0.01, 5, ("delta",))  # ends exactly on stopTime
        with pytest.raises(FMICallException):
            plant.do_step(0.05, 0.01)
        assert "cannot step past stopTime: currentCommunicationPoint + communicationStepSize = 0.06" in plant.text()


@pytest.mark.parametrize("suffix", ["", "-fmi3"])
def test_wrong_token_and_unsupported_interface_fail_to_instantiate(built_fmus, suffix):
    with pytest.raises(Exception, match="[Ff]ailed to instantiate"):
        Plant(built_fmus["BicycleLateral" + suffix], guid="{00000000-0000-4000-8000-000000000000}")
    with pytest.raises(Exception, match="[Ff]ailed to instantiate"):
        Plant(built_fmus["StepperActuator" + suffix], "ModelExchange")


# ---- logging -----------------------------------------------------------------------------------------------

@pytest.mark.parametrize("suffix", ["", "-fmi3"])
def test_logging_respects_logging_on_and_categories(built_fmus, suffix):
    v = 3 if suffix else 2
    path = built_fmus["VehicleLongitudinal" + suffix]
    with Plant(path, logging_on=False) as silent:
        with pytest.raises(FMICallException):
            silent.do_step(0.0, 0.01)
        assert silent.messages == []
    with Plant(path) as plant:  # loggingOn = true: all categories
        plant.initialize()
        categories = {c for _, c, _ in plant.messages}
        assert categories == {"logEvents"}
        assert f"fmi{v}ExitInitializationMode: InitializationMode -> {STEP_STATE[v]}" in plant.text()
    with Plant(path) as plant:
        plant.fmu.setDebugLogging(True, ["logStatusError"])
        before = len(plant.messages)
        plant.initialize()
        with pytest.raises(FMICallException):
            plant.set(m=1.0)
        assert [c for _, c, _ in plant.messages[before:]] == ["logStatusError"]
    with Plant(path) as plant:
        with pytest.raises(FMICallException):
            plant.fmu.setDebugLogging(True, ["logNoSuchThing"])
        assert 'unknown log category "logNoSuchThing"' in plant.text()
    with Plant(path) as plant:
        plant.fmu.setDebugLogging(False, [])
        before = len(plant.messages)
        plant.initialize()
        with pytest.raises(FMICallException):
            plant.set(m=1.0)
        assert plant.messages[before:] == []


def test_percent_signs_reach_an_fmi2_logger_intact(built_fmus):
    """FMI 2.0 loggers take a format string: the FMU escapes '%', so fmpy's formatting logger
    proxy shows it as is."""
    with Plant(built_fmus["BicycleLateral"], fmpy_logger_proxy=True) as plant:
        with pytest.raises(FMICallException):
            plant.fmu.setDebugLogging(True, ["100%s"])
        assert 'unknown log category "100%s"' in plant.text()


# ---- integrator ----------------------------------------------------------------------------------------------

def _yaw_after(path, integrator_step, h, n):
    with Plant(path) as plant:
        plant.initialize(integrator_step=integrator_step, delta=0.05, vx=3.0, psidot0=0.5, ydot0=-0.3)
        return plant.run(0.0, h, n, ("psidot", "Y"))[-1]


@pytest.mark.parametrize("suffix", ["", "-fmi3"])
def test_integrator_step_is_a_parameter_with_fourth_order_error(built_fmus, suffix):
    """RK4 error shrinks 16x per halving of integrator_step (20, 10, 5 ms; state after 0.2 s of a
    transient at vx = 3 m/s, where the fastest eigenvalue is about -26 1/s)."""
    path = built_fmus["BicycleLateral" + suffix]
    exact = _yaw_after(path, 1e-4, 0.04, 5)
    errors = [np.max(np.abs(_yaw_after(path, step, 0.04, 5) - exact)) for step in (0.02, 0.01, 0.005)]
    assert errors[0] > 1e-7
    assert 10 < errors[0] / errors[1] < 25 and 10 < errors[1] / errors[2] < 25


@pytest.mark.parametrize("suffix", ["", "-fmi3"])
def test_substeps_land_exactly_on_communication_points(built_fmus, suffix):
    """A communication step that is not a multiple of integrator_step (10.5 ms, or 0.4 ms < 1 ms)
    ends exactly on the communication point: the next doStep at t + h is accepted and the result
    matches a run on a fine grid."""
    path = built_fmus["BicycleLateral" + suffix]
    fine = _yaw_after(path, 1e-4, 0.0105 * 4, 25)
    odd = _yaw_after(path, 1e-3, 0.0105, 100)
    small = _yaw_after(path, 1e-3, 0.0004, 2625)
    assert odd == pytest.approx(fine, abs=1e-9)
    assert small == pytest.approx(fine, abs=1e-9)


@pytest.mark.parametrize("stem", CONTINUOUS_FMUS)
def test_model_exchange_derivatives(built_fmus, stem):
    """getDerivatives at a set state equals the equations (independent formulas), no event indicators."""
    import ctypes

    from plant_reference import (
        LAT,
        LONG,
        NONLINEAR,
        WHEEL,
        bicycle_rhs,
        longitudinal_rhs,
        nonlinear_rhs,
        wheel_rhs,
    )

    with Plant(built_fmus[stem], "ModelExchange") as plant:
        plant.initialize()
        plant.fmu.setTime(1.5)
        if stem.startswith("VehicleLongitudinalWheel"):
            plant.set(u=0.4, theta=-0.03, s=1.7, mu=0.6)
            x = [12.0, 5.0, 12.3, 1.1]  # [v, x, R omega, u_act]
            plant.set_states(x)
            dv, dx, domega, du = wheel_rhs(0.0, [12.0, 5.0, 12.3 / WHEEL["R"], 1.1], 0.4, -0.03, 0.6, WHEEL)
            expected = [dv, dx, WHEEL["R"] * domega, du]
        elif stem.startswith("BicycleNonlinear"):
            plant.set(delta=0.04)
            x = [0.1, 0.2, 0.3, 0.05, 4.0, 5.0]
            plant.set_states(x)
            expected = nonlinear_rhs(0.0, np.array(x), 0.04, NONLINEAR)
        elif stem.startswith("Vehicle"):
            plant.set(u=0.4, theta=-0.03, s=1.7)
            plant.set_states([12.0, 5.0])
            expected = longitudinal_rhs(0.0, [12.0, 5.0], 0.4, -0.03, 1.7, LONG)
        else:
            plant.set(delta=0.04)
            x = [0.1, 0.2, 0.3, 0.05, 4.0, 5.0]
            plant.set_states(x)
            expected = bicycle_rhs(0.0, np.array(x), 0.04, LAT)
        assert plant.get_derivatives() == pytest.approx(expected, rel=1e-14, abs=1e-15)
        plant.fmu.getEventIndicators((ctypes.c_double * 0)(), 0)
        assert plant.get("time") == [1.5]



@pytest.mark.parametrize("stem", ["VehicleLongitudinal", "VehicleLongitudinal-fmi3", "StepperActuator",
                                  "StepperActuator-fmi3"])
def test_non_finite_communication_points_and_steps_are_errors(built_fmus, stem):
    fn = "fmi3DoStep" if stem.endswith("-fmi3") else "fmi2DoStep"
    outputs = OUTPUTS[stem.removesuffix("-fmi3")]
    for t, h, message in ((math.nan, 0.1, "currentCommunicationPoint = nan does not match the current time 0.1"),
                          (math.inf, 0.1, "currentCommunicationPoint = inf does not match the current time 0.1"),
                          (0.1, math.inf, "communicationStepSize = inf must be finite"),
                          (0.1, math.nan, "communicationStepSize = nan must be finite")):
        with started(built_fmus[stem], stem) as plant:
            plant.do_step(0.0, 0.1)
            before = plant.get(*outputs)
            with pytest.raises(FMICallException):
                plant.do_step(t, h)
            assert f"{fn}: {message}" in plant.text()
            assert plant.get(*outputs) == before  # nothing was integrated
            with pytest.raises(FMICallException):  # and the instance is in the Error state
                plant.do_step(0.1, 0.1)


@pytest.mark.parametrize("suffix", ["", "-fmi3"])
@pytest.mark.parametrize("start,stop,message", [
    (math.nan, None, "startTime = nan must be finite"),
    (-math.inf, 1.0, "startTime = -inf must be finite"),
    (0.0, math.nan, "stopTime = nan must be finite (or not defined)"),
    (0.0, math.inf, "stopTime = inf must be finite (or not defined)"),
])
def test_non_finite_start_or_stop_time_is_an_error(built_fmus, suffix, start, stop, message):
    fn = "fmi3EnterInitializationMode" if suffix else "fmi2SetupExperiment"
    with Plant(built_fmus["VehicleLongitudinal" + suffix]) as plant:
        with pytest.raises(FMICallException):
            plant.enter_initialization(start, stop)
        assert f"{fn}: {message}" in plant.text()
    with Plant(built_fmus["VehicleLongitudinal" + suffix]) as plant:  # finite times are fine
        plant.initialize(start_time=1.5, stop_time=None if stop is None else 3.0)
        plant.do_step(1.5, 0.1)


@pytest.mark.parametrize("stem", ["StepperActuator", "VehicleLongitudinal-fmi3"])
def test_deserialisation_accepts_only_one_valid_state_machine_state(built_fmus, stem):
    import struct

    with started(built_fmus[stem], stem) as plant:
        blob = bytearray(plant.fmu.serializeFMUState(plant.fmu.getFMUState()))
    data_size = struct.unpack_from("I", blob, 20)[0]  # SerialHeader: magic[8], format, version, interface, size
    offset = len(blob) - data_size  # FmuData starts with the state-machine state
    assert struct.unpack_from("i", blob, offset)[0] == 1 << 4  # ST_STEP
    # 0, two bits, every bit, an unknown bit, and EventMode / ContinuousTimeMode (Model Exchange)
    for bad in (0, 0x12, 0x7F, 1 << 7, 1 << 2, 1 << 3):
        damaged = bytearray(blob)
        struct.pack_into("i", damaged, offset, bad)
        with Plant(built_fmus[stem]) as fresh:
            with pytest.raises(FMICallException):
                fresh.fmu.deserializeFMUState(bytes(damaged))
            assert f"state-machine state {bad:#x} is not a state of a Co-Simulation instance" in fresh.text()
    for good in (1 << 0, 1 << 4, 1 << 6):  # Instantiated, StepMode, Error
        fine = bytearray(blob)
        struct.pack_into("i", fine, offset, good)
        with Plant(built_fmus[stem]) as fresh:
            state = fresh.fmu.deserializeFMUState(bytes(fine))
            fresh.fmu.setFMUState(state)
            fresh.fmu.freeFMUState(state)
