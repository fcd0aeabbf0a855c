"""The lateral MPC with stiffness adaptation, in closed loop with the real StepperActuator and
BicycleLateral / BicycleNonlinear FMUs: where the fixed model fails, the adaptive one holds."""

import math

import numpy as np
import pytest
from project import SCENARIOS

import controllers
from controllers.base import ParameterError
from cosim.runner import run_system
from cosim.scenario import parse_run_text
from cosim.system import apply_overrides, build_system

CAR_CF, CAR_CR = 19000.0, 33000.0  # the controller's nominal model (passenger car, per tyre)
EXTRA = ["mpc.Cf_model", "mpc.Cr_model", "mpc.Cf_est", "mpc.Cr_est", "mpc.stiffness_trusted"]


def run(name, overrides, plant="BicycleLateral"):
    path = SCENARIOS / name
    text = path.read_text()
    assert "../fmus/build/BicycleLateral.fmu" in text  # the one line that swaps the plant
    spec = parse_run_text(text.replace("BicycleLateral.fmu", f"{plant}.fmu"), str(path))
    system = build_system(apply_overrides(spec, overrides))
    system.recorded = list(dict.fromkeys([*system.recorded, *EXTRA]))
    return run_system(system)


def lane_change_20(adaptation, front=1.0, rear=0.7):
    return run("paper2_lane_change_car.yaml", {
        "plant": {"vx": 20.0, "Cf": front * CAR_CF, "Cr": rear * CAR_CR}, "speed": {"vx": 20.0},
        "mpc": {"adaptation": adaptation}})


def test_rear_tyres_30_percent_softer_at_20ms_the_fixed_model_fails_and_the_adaptive_holds(built_fmus):
    fixed = lane_change_20("none")
    assert not fixed.ok and "InfeasibleQPError" in str(fixed.error)  # the car weaves out of the QP's reach
    adaptive = lane_change_20("stiffness")
    assert adaptive.ok, adaptive.error
    frame = adaptive.frame
    error = (frame["plant.Y"] - frame["mpc.y_ref"]).abs()
    assert error.iloc[-1] < 0.05 and error[frame["time"] >= 15.0].max() < 0.05
    assert frame["mpc.fallback"].max() == 0.0
    # the model the MPC predicts with: the plant's stiffness, to two quantisation steps (2 % each)
    assert frame["mpc.Cf_model"].iloc[-1] == pytest.approx(CAR_CF, rel=0.04)
    assert frame["mpc.Cr_model"].iloc[-1] == pytest.approx(0.7 * CAR_CR, rel=0.04)
    trusted = frame["time"][frame["mpc.stiffness_trusted"] > 0]
    steering = frame["time"][frame["mpc.delta_cmd"].abs() > 1e-3]
    assert steering.min() + 0.5 <= trusted.min() < 3.0  # five excited samples after the first steering
    after_t0 = frame[frame["time"] > 0]
    changed = after_t0[["mpc.Cf_model", "mpc.Cr_model"]].diff().abs().sum(axis=1).to_numpy() > 0
    changes = after_t0["time"].to_numpy()[changed]
    assert len(changes) <= 10 and changes.max() < 5.0  # rebuilt while converging, then kept (hysteresis)


def test_before_the_estimate_is_trusted_the_adaptive_mpc_is_the_fixed_one(built_fmus):
    """Straight driving gives no excitation: the adaptive controller steers exactly as the fixed."""
    overrides = {"plant": {"Cf": 1.3 * CAR_CF}, "mpc": {"lane_change_X_start": 150.0}}
    runs = [run("paper2_lane_change_car.yaml", dict(overrides, mpc={**overrides["mpc"], "adaptation": a}))
            for a in ("none", "stiffness")]
    straight = runs[0].frame["plant.X"] < 140.0
    assert straight.sum() > 1000
    for column in ("mpc.delta_cmd", "plant.Y"):
        np.testing.assert_array_equal(runs[0].frame[column][straight], runs[1].frame[column][straight])
    assert runs[1].frame["mpc.stiffness_trusted"][straight].max() == 0.0


def test_the_pacejka_twin_the_estimate_is_its_linear_range_stiffness(built_fmus):
    """On the Pacejka plant the estimate is the secant stiffness of the slip range the manoeuvre
    uses, below the small-slip value by a few per cent (samples past est_max_slip are not used)."""
    result = run("paper2_lane_change_car.yaml", {"mpc": {"adaptation": "stiffness"},
                                                 "plant": {"Cf": 0.7 * CAR_CF, "Cr": 1.3 * CAR_CR}},
                 plant="BicycleNonlinear")
    assert result.ok, result.error
    assert result.metadata["fmus"]["plant"]["model_name"] == "BicycleNonlinear"
    frame = result.frame
    assert frame["mpc.stiffness_trusted"].iloc[-1] == 1.0
    Cf, Cr = frame["mpc.Cf_est"].iloc[-1], frame["mpc.Cr_est"].iloc[-1]
    assert Cf == pytest.approx(0.7 * CAR_CF, rel=0.05) and Cr == pytest.approx(1.3 * CAR_CR, rel=0.05)


def test_adaptation_parameters_are_checked():
    with pytest.raises(ParameterError, match=r"'stiffness_resolution' must be a number in \(0, 0.5\], got 0.0"):
        controllers.create("lateral_mpc", {"adaptation": "stiffness", "stiffness_resolution": 0.0})
    with pytest.raises(ParameterError, match=r"est_delay_max \(0.2 s\) must be below sample_period"):
        controllers.create("lateral_mpc", {"adaptation": "stiffness", "est_delay_max": 0.2})
    with pytest.raises(ParameterError, match=r"'est_low' must be a number in \(0, 1\), got 1.2"):
        controllers.create("lateral_mpc", {"adaptation": "stiffness", "est_low": 1.2})
    with pytest.raises(ParameterError, match="min_slip < max_slip"):
        controllers.create("lateral_mpc", {"adaptation": "stiffness", "est_max_slip": 1e-3})


def test_without_adaptation_the_outputs_say_the_nominal_model():
    mpc = controllers.create("lateral_mpc", {})
    out = mpc.step(0.0, {"y": 0.0, "ydot": 0.0, "psi": 0.0, "psidot": 0.0, "X": 0.0, "Y": 0.0, "vx": 10.0,
                         "delta": 0.0})
    assert (out["Cf_model"], out["Cr_model"], out["Cf_est"], out["Cr_est"]) == (CAR_CF, CAR_CR, CAR_CF, CAR_CR)
    assert out["stiffness_trusted"] == 0.0 and math.isfinite(out["delta_cmd"])
