"""``reference_preview``: the longitudinal MPC sees the road profile's reference over its horizon
(``r_j = v_ref(t_k + j Ts)``) instead of the current ``v_ref`` held constant, through the real
plant FMU, OSQP and the run's builder."""

from __future__ import annotations

import numpy as np
import pytest
from longitudinal_runs import step_road_text
from project import SCENARIOS

from cosim.errors import ConfigError
from cosim.runner import run_system
from cosim.system import load_run_system


def _run(path, preview: bool, **more):
    overrides = {"mpc": {"reference_preview": preview, **more}}
    result = run_system(load_run_system(path, overrides=overrides))
    assert result.ok, result.error
    return result.frame


def _step_road(tmp_path, fmu):
    path = tmp_path / "step.yaml"
    path.write_text(step_road_text(fmu, "{weights: fixed, ny: 20, nu: 5}", 20.0, 10, 20, 25, 20.0,
                                   "plant.v, mpc.u, mpc.v_ref"))
    return path


def test_preview_acts_before_a_step_of_the_reference(built_fmus, tmp_path):
    path = _step_road(tmp_path, built_fmus["VehicleLongitudinal"])
    held, preview = _run(path, False), _run(path, True)
    before = (held["time"] >= 8.0) & (held["time"] < 10.0)  # commands of 8.0 .. 9.9 s: the step is at 10 s, the horizon 2 s
    assert np.allclose(held.loc[before, "mpc.u"], held.loc[before, "mpc.u"].iloc[0], atol=1e-3)  # no notice
    assert preview.loc[before, "mpc.u"].max() > held.loc[before, "mpc.u"].max() + 0.2  # it starts early
    # the step at 10 s enters the horizon (t_k + ny Ts) at t_k = 8.0 s: the command computed then
    # (in the row of 8.0 s, docs/orchestrator.md) is the first that differs
    differs = (preview["mpc.u"] - held["mpc.u"]).abs() > 1e-12
    assert preview["time"][differs].min() == pytest.approx(8.0)
    e_held = np.sqrt(np.mean((held["plant.v"] - held["mpc.v_ref"]) ** 2))
    e_preview = np.sqrt(np.mean((preview["plant.v"] - preview["mpc.v_ref"]) ** 2))
    assert e_preview < 0.9 * e_held  # (both keep the steady offset of W3 > 0: docs/longitudinal-mpc.md)
    assert (preview["mpc.v_ref"] == held["mpc.v_ref"]).all()  # v_ref is still echoed as received


def test_a_constant_reference_gives_the_same_run_with_or_without_preview(built_fmus, tmp_path):
    path = _step_road(tmp_path, built_fmus["VehicleLongitudinal"])
    text = path.read_text().replace("{profile: step, times: [0, 10], values: [20, 25], unit: m/s}",
                                    "{profile: constant, value: 22.0, unit: m/s}")
    path.write_text(text)
    held, preview = _run(path, False), _run(path, True)
    for column in ("plant.v", "mpc.u"):
        assert np.array_equal(held[column].to_numpy(), preview[column].to_numpy())


def test_preview_on_the_paper_road_tracks_better(built_fmus):
    path = SCENARIOS / "paper1_adaptive.yaml"
    held, preview = _run(path, False), _run(path, True)
    rms = [float(np.sqrt(np.mean((f["plant.v"] - f["mpc.v_ref"]) ** 2))) for f in (held, preview)]
    assert rms[1] < 0.9 * rms[0]


def test_preview_needs_a_source_profile_driving_v_ref(built_fmus, tmp_path):
    path = _step_road(tmp_path, built_fmus["VehicleLongitudinal"])
    text = path.read_text().replace("  - {from: road.v_ref, to: mpc.v_ref}\n", "  - {from: plant.v, to: mpc.v_ref}\n")
    path.write_text(text)
    with pytest.raises(ConfigError) as info:
        load_run_system(path, overrides={"mpc": {"reference_preview": True}})
    assert "reference_preview needs mpc.v_ref driven by a source participant's Real profile" in str(info.value)
    assert "it is driven by plant.v" in str(info.value)


def test_the_native_controller_fmu_refuses_preview():
    from controllers.longitudinal.mpc import LongitudinalMPCConfig
    from cosim.export.native_controller import NativeExportError, _check_native

    with pytest.raises(NativeExportError, match="reference_preview = true"):
        _check_native("longitudinal_mpc", LongitudinalMPCConfig(reference_preview=True))
