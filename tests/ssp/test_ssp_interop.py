"""The paper-1 closed loop exported to SSP, run in Ecos and in libcosim, against ``cosim run``.

The archive (``cosim export-ssp scenarios/paper1_adaptive.yaml``) holds the plant FMU, the
controller FMU (pythonfmu, running ``longitudinal_mpc`` in this Python) and the road as a table
FMU. Both importers load it with their own SSP readers (``EcosSimulation(ssp_path=...)``,
``CosimExecution.from_ssp_file``), including the parameter sets and the deg -> rad
``ssc:LinearTransformation``; nothing is mocked.

Both importers are Jacobi masters, so the reference is ``cosim run --algorithm jacobi`` of the
original YAML. Tolerances, relative to max(1, |value|), from what differs:

* libcosim counts integer nanoseconds and passes ``h_k = t_{k+1} - t_k`` converted to double,
  as cosim does (the difference of two points of the exact grid, which fmpy passes too), so
  libcosim reproduces cosim's Jacobi run to the last bit (measured: 0.0 on every signal of both
  papers' loops). ``LIBCOSIM_TOL = 1e-12``.
* Ecos passes the nominal step h = 0.1 and accumulates ``t += h``; h differs from cosim's
  ``t_{k+1} - t_k`` by a few ulps, the plant's RK4 substeps differ in the last bits, and the MPC
  (OSQP, ADMM stopped at eps 1e-5, warm-started) carries those 1e-16 relative differences along
  the 1000 steps (measured max |Ecos - cosim|: 2.3e-10 m/s on v, 7.6e-10 m/s2 on u).
  ``ECOS_TOL = 1e-8``.

One output is read differently: ``plant.a`` depends directly on the input ``u`` (direct
feedthrough). cosim and libcosim record it as the FMU reported it right after ``doStep``; Ecos'
``get_real`` returns it after the next input transfer, i.e. computed with ``u_k`` instead of
``u_{k-1}`` (measured: max |Ecos - cosim| on a is 0.32 m/s2, at the steps where u changes;
libcosim's a equals cosim's to 1e-11). The states and every controller output agree, so ``plant.a``
is compared for libcosim only (``FEEDTHROUGH``).

The default Gauss-Seidel run differs from both by the one-step delay Jacobi puts on every
connection (the controller's u_k reaches the plant one step later): measured max 0.27 m/s on v,
0.31 m/s2 on u over the 100 s road. The tests check that this difference is real (> 1e-3) and
reported, not that it vanishes.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from interop_reference import after_each_step, sampled_names
from project import SCENARIOS, require_module

from cosim.runner import run_system
from cosim.scenario import load_run
from cosim.system import build_system

ECOS_TOL = 1e-8
LIBCOSIM_TOL = 1e-12
SIGNALS = ("plant.v", "plant.x", "plant.a", "mpc.u", "mpc.du", "mpc.J", "mpc.W1", "mpc.W3")
FEEDTHROUGH = ("plant.a",)  # read after the input transfer by Ecos (module docstring)


def cosim_run(algorithm: str, yaml=SCENARIOS / "paper1_adaptive.yaml"):
    system = build_system(replace(load_run(yaml), algorithm=algorithm))
    result = run_system(system)
    assert result.ok, result.error
    result.sampled = sampled_names(system)
    return result


def _after_each_step(result, signal_map, signal: str) -> np.ndarray:
    # cosim records t_0 .. t_N (a controller's command in the row it was computed); the importers
    # are read after steps 1 .. N.
    return after_each_step(result.frame, signal, result.sampled)


def differences(external, reference, signal_map) -> dict[str, float]:
    return {s: float(np.max(np.abs(external.values[signal_map[s]] - _after_each_step(reference, signal_map, s))))
            for s in SIGNALS}


def _assert_within(external, reference, signal_map, tolerance, skip=()):
    for s in SIGNALS:
        if s in skip:
            continue
        ref = _after_each_step(reference, signal_map, s)
        err = np.abs(external.values[signal_map[s]] - ref) / np.maximum(1.0, np.abs(ref))
        assert err.max() <= tolerance, (
            f"{external.importer}: {s} differs from cosim (jacobi) by up to "
            f"{np.abs(external.values[signal_map[s]] - ref).max():.3e} (first at step {int(np.argmax(err > tolerance))})")


@pytest.fixture(scope="module")
def references(built_fmus):
    return {"jacobi": cosim_run("jacobi"), "gauss-seidel": cosim_run("gauss-seidel")}


def _signals(signal_map):
    return [signal_map[s] for s in SIGNALS]


def test_paper1_ssp_in_ecos_matches_cosim_jacobi(paper1_ssp, references):
    require_module("ecospy", "the Ecos round trip needs ecospy and Debian's libtbb12")
    from cosim.export.external import run_in_ecos

    ecos = run_in_ecos(paper1_ssp.path, _signals(paper1_ssp.signal_map))
    assert ecos.steps == 1000 and abs(ecos.times[-1] - 100.0) < 1e-9
    _assert_within(ecos, references["jacobi"], paper1_ssp.signal_map, ECOS_TOL, skip=FEEDTHROUGH)
    gs = differences(ecos, references["gauss-seidel"], paper1_ssp.signal_map)
    assert 1e-3 < gs["plant.v"] < 0.5, gs  # the one-step delay of Jacobi, measured 0.27 m/s


def test_paper1_ssp_in_libcosim_matches_cosim_jacobi(paper1_ssp, references):
    require_module("libcosimpy", "the libcosim round trip needs libcosimpy")
    from cosim.export.external import run_in_libcosim

    lc = run_in_libcosim(paper1_ssp.path, _signals(paper1_ssp.signal_map))
    assert lc.steps == 1000 and lc.times[-1] == 100.0
    _assert_within(lc, references["jacobi"], paper1_ssp.signal_map, LIBCOSIM_TOL)
    gs = differences(lc, references["gauss-seidel"], paper1_ssp.signal_map)
    assert 1e-3 < gs["plant.v"] < 0.5, gs
    # The road's deg -> rad conversion really went through libcosim's linear transformation.
    assert np.abs(references["jacobi"].frame["mpc.theta"]).max() > 0.1


def test_controller_fmu_loop_built_with_the_ecos_api(paper1_ssp, references, tmp_path):
    # Not through SSP: the three FMUs added one by one, the conversion as a connection modifier.
    ecospy = require_module("ecospy", "the Ecos round trip needs ecospy and Debian's libtbb12")
    import zipfile

    with zipfile.ZipFile(paper1_ssp.path) as archive:
        archive.extractall(tmp_path)
    ecospy.EcosLib.set_log_level("err")
    deg = np.pi / 180.0
    with ecospy.EcosSimulationStructure() as structure:
        for name, source in paper1_ssp.components.items():
            structure.add_model(name, str(tmp_path / source))
        for source, sink, modifier in (("plant::v", "mpc::v", None), ("road::v_ref", "mpc::v_ref", None),
                                       ("road::theta", "mpc::theta", lambda x: x * deg),
                                       ("road::s", "mpc::s", None), ("mpc::u", "plant::u", None),
                                       ("road::theta", "plant::theta", lambda x: x * deg),
                                       ("road::s", "plant::s", None)):
            structure.make_real_connection(source, sink, modifier)
        assert structure.add_parameter_set("start", {"plant::v0": 20.0, "mpc::ny": 20, "mpc::nu": 5,
                                                     "mpc::sample_period": 0.1, "mpc::weights": "adaptive"})
        v = np.empty(1000)
        with ecospy.EcosSimulation(structure=structure, step_size=0.1) as sim:
            assert sim.init(start_time=0, parameter_set="start"), ecospy.EcosLib.get_last_error()
            for k in range(1000):
                sim.step()
                v[k] = sim.get_real("plant::v")
            sim.terminate()
    reference = _after_each_step(references["jacobi"], None, "plant.v")
    assert np.abs(v - reference).max() <= ECOS_TOL * np.abs(reference).max()


# Paper 2's lateral MPC: the small car's lane change at 1 m/s, the BicycleLateral FMU (small-car
# parameters) steered directly by lateral_mpc's delta_cmd (no actuator), the speed from a source.
LANE_CHANGE = """\
name: lane_change_1ms
time: {{start: 0.0, stop: 20.0, step: 0.1}}
participants:
  plant:
    fmu: {fmu}
    parameters: {{vx: 1.0, m: 3.74, Iz: 0.04712, lf: 0.15875, lr: 0.17145, Cf: 47.0, Cr: 50.5}}
  mpc:
    controller: lateral_mpc
    parameters: {{parameter_set: small_car, scenario: lane_change}}
  speed:
    source:
      vx: {{profile: constant, value: 1.0, unit: m/s}}
connections:
  - {{from: plant.y, to: mpc.y}}
  - {{from: plant.ydot, to: mpc.ydot}}
  - {{from: plant.psi, to: mpc.psi}}
  - {{from: plant.psidot, to: mpc.psidot}}
  - {{from: plant.X, to: mpc.X}}
  - {{from: plant.Y, to: mpc.Y}}
  - {{from: speed.vx, to: mpc.vx}}
  - {{from: mpc.delta_cmd, to: plant.delta}}
"""
LATERAL_SIGNALS = ("plant.Y", "plant.psi", "plant.psidot", "plant.X", "mpc.delta_cmd", "mpc.y_ref", "mpc.J")


@pytest.fixture(scope="module")
def lane_change(built_fmus, tmp_path_factory):
    from cosim.export.ssp import export_ssp

    folder = tmp_path_factory.mktemp("lane")
    run_file = folder / "lane_change_1ms.yaml"
    run_file.write_text(LANE_CHANGE.format(fmu=built_fmus["BicycleLateral"]))
    report = export_ssp(run_file, folder / "lane_change_1ms.ssp")
    return run_file, report, {a: cosim_run(a, run_file) for a in ("jacobi", "gauss-seidel")}


def test_lateral_lane_change_ssp_imports_identically(lane_change):
    from cosim.system import load_system

    _, report, references = lane_change
    imported = run_system(load_system(report.path))
    assert imported.ok, imported.error
    frame = references["gauss-seidel"].frame
    for column in frame.columns:
        if column != "time" and not column.endswith("solve_time"):
            np.testing.assert_array_equal(imported.frame[report.signal_map[column]].to_numpy(),
                                          frame[column].to_numpy(), err_msg=column)
    assert abs(frame["plant.Y"].iloc[-1] - 1.0) < 1e-3  # the lane change happened (1 m lane, small car)


@pytest.mark.parametrize("importer", ["ecos", "libcosim"])
def test_lateral_lane_change_in_importers_matches_cosim_jacobi(lane_change, importer):
    require_module("ecospy" if importer == "ecos" else "libcosimpy", f"the {importer} round trip")
    from cosim.export.external import run_in_ecos, run_in_libcosim

    _, report, references = lane_change
    run = (run_in_ecos if importer == "ecos" else run_in_libcosim)(
        report.path, [report.signal_map[s] for s in LATERAL_SIGNALS])
    for s in LATERAL_SIGNALS:
        ref = _after_each_step(references["jacobi"], report.signal_map, s)
        err = np.abs(run.values[report.signal_map[s]] - ref) / np.maximum(1.0, np.abs(ref))
        assert err.max() <= ECOS_TOL, (importer, s, float(err.max()))  # measured <= 6e-15
    gs = np.abs(run.values["plant.Y"] - _after_each_step(references["gauss-seidel"], report.signal_map, "plant.Y")).max()
    assert 1e-4 < gs < 0.05, gs  # the one-step delay: measured 7.0e-3 m


LATERAL = SCENARIOS / "paper2_lane_change_1ms.yaml"

# The lateral lane change at 1 m/s of paper 2 as the scenario file has it (stepper actuator in the
# loop, T_s = 0.01 s, the MPC sampling every 0.1 s inside its FMU). Defined when the file exists
# (no skip under CI).
if LATERAL.exists():
    def test_lateral_lane_change_scenario_imports_identically(built_fmus, tmp_path):
        from cosim.export.ssp import export_ssp
        from cosim.system import load_system

        report = export_ssp(LATERAL, tmp_path / "lane_change.ssp")
        # (one warning per plant FMU built for this machine only: the CI build is native)
        assert [w for w in report.warnings if "has binaries for linux64 only" not in w] == []
        original = cosim_run("gauss-seidel", LATERAL)
        imported = run_system(load_system(report.path))
        assert imported.ok, imported.error
        for s in original.frame.columns:
            if s != "time" and not s.endswith("solve_time"):
                np.testing.assert_array_equal(imported.frame[report.signal_map[s]].to_numpy(),
                                              original.frame[s].to_numpy(), err_msg=s)


    @pytest.mark.parametrize("importer", ["ecos", "libcosim"])
    def test_lateral_lane_change_ssp_matches_cosim_jacobi(built_fmus, tmp_path, importer):
        from cosim.export.external import run_in_ecos, run_in_libcosim
        from cosim.export.ssp import export_ssp

        require_module("ecospy" if importer == "ecos" else "libcosimpy")
        report = export_ssp(LATERAL, tmp_path / "lane_change.ssp")
        reference = cosim_run("jacobi", LATERAL)
        signals = [c for c in reference.frame.columns if c != "time" and not c.endswith("solve_time")]
        run = (run_in_ecos if importer == "ecos" else run_in_libcosim)(
            report.path, [report.signal_map[s] for s in signals])
        tolerance = ECOS_TOL if importer == "ecos" else LIBCOSIM_TOL
        for s in signals:
            ref = _after_each_step(reference, report.signal_map, s)
            err = np.abs(run.values[report.signal_map[s]] - ref) / np.maximum(1.0, np.abs(ref))
            assert err.max() <= tolerance, (s, float(err.max()))


if __name__ == "__main__":  # pragma: no cover - prints the round-trip table of docs/exchange.md
    import tempfile
    from pathlib import Path

    from cosim.export.external import run_in_ecos, run_in_libcosim
    from cosim.export.ssp import export_ssp
    from cosim.fmubuild import build_all

    build_all()
    report = export_ssp(SCENARIOS / "paper1_adaptive.yaml", Path(tempfile.mkdtemp()) / "paper1.ssp")
    refs = {"jacobi": cosim_run("jacobi"), "gauss-seidel": cosim_run("gauss-seidel")}
    signals = _signals(report.signal_map)
    print("paper 1, longitudinal MPC, 1000 steps of 0.1 s: max |importer - cosim|")
    for run in (run_in_ecos(report.path, signals), run_in_libcosim(report.path, signals)):
        for algorithm, ref in refs.items():
            diffs = differences(run, ref, report.signal_map)
            print(f"{run.importer:9s} vs cosim {algorithm:12s}", "  ".join(f"{k} {v:.1e}" for k, v in diffs.items()))
    folder = Path(tempfile.mkdtemp())
    lane = folder / "lane_change_1ms.yaml"
    lane.write_text(LANE_CHANGE.format(fmu={r.path.stem: r.path for r in build_all()}["BicycleLateral"]))
    report = export_ssp(lane, folder / "lane_change_1ms.ssp")
    refs = {"jacobi": cosim_run("jacobi", lane), "gauss-seidel": cosim_run("gauss-seidel", lane)}
    signals = [report.signal_map[s] for s in LATERAL_SIGNALS]
    print("paper 2, lateral MPC, small car lane change at 1 m/s, 200 steps of 0.1 s")
    for run in (run_in_ecos(report.path, signals), run_in_libcosim(report.path, signals)):
        for algorithm, ref in refs.items():
            diffs = {s: float(np.abs(run.values[report.signal_map[s]] - _after_each_step(ref, report.signal_map, s)).max())
                     for s in LATERAL_SIGNALS}
            print(f"{run.importer:9s} vs cosim {algorithm:12s}", "  ".join(f"{k} {v:.1e}" for k, v in diffs.items()))
    report = export_ssp(LATERAL, folder / "paper2_lane_change_1ms.ssp")
    refs = {"jacobi": cosim_run("jacobi", LATERAL), "gauss-seidel": cosim_run("gauss-seidel", LATERAL)}
    names = ["plant.Y", "plant.psi", "actuator.delta", "mpc.delta_cmd", "mpc.y_ref"]
    print("paper 2, scenarios/paper2_lane_change_1ms.yaml (stepper in the loop), 2000 steps of 0.01 s")
    for run in (run_in_ecos(report.path, [report.signal_map[s] for s in names]),
                run_in_libcosim(report.path, [report.signal_map[s] for s in names])):
        for algorithm, ref in refs.items():
            diffs = {s: float(np.abs(run.values[report.signal_map[s]] - _after_each_step(ref, report.signal_map, s)).max())
                     for s in names}
            print(f"{run.importer:9s} vs cosim {algorithm:12s}", "  ".join(f"{k} {v:.1e}" for k, v in diffs.items()))
