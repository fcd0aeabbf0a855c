"""Our co-simulation FMUs, FMI 2.0 and FMI 3.0, in Ecos (via ecospy).

Each run is compared with the plain fmpy loop of ``interop_reference.run_fmpy``: same binaries,
same step, same start values, same (Jacobi) order, so the results must agree to round-off; see
``TOLERANCE``.

Ecos (``simulation.cpp``, ``fixed_step_algorithm.cpp``): ``init`` enters initialization mode,
applies the named parameter set, runs rounds of set/get/transfer, exits initialization mode and
transfers once more. Each ``step`` lets every instance apply its pending sets, ``doStep(t, h)`` and
read its outputs; only then are connections transferred (Jacobi). Ecos keeps time as a double,
``t += h``, so after many steps its communication points drift by round-off from ``k*h`` (our
plants are time-invariant, so that cannot change their outputs).

Ecos needs Intel TBB at run time (Debian ``libtbb12``); without it ``import ecospy`` fails and
these tests skip (under ``CI=true`` they fail instead).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from interop_reference import (
    CASES,
    CHAIN_BICYCLE,
    CHAIN_CONNECTION,
    CHAIN_OUTPUTS,
    CHAIN_STEPPER,
    N_STEPS,
    OUTPUTS,
    STEP,
    Connection,
    Grid,
    Instance,
    Results,
    max_abs_differences,
    run_fmpy,
)
from project import require_module

# Same compiled code, same doubles (inputs, parameters, communication points, step sizes), same
# order: the runs agree to the last bit (measured: 0.0). 1e-12 relative to max(1, |value|) leaves
# room only for a last-digit difference.
TOLERANCE = 1e-12


def ecos_grid(step: float = STEP, n_steps: int = N_STEPS) -> Grid:
    """The ``(t_k, h)`` Ecos passes to doStep: ``h`` as given, time accumulated ``t += h``."""
    grid, t = [], 0.0
    for _ in range(n_steps):
        grid.append((t, step))
        t += step
    return grid


FMI_VARIANTS = {"fmi2": "", "fmi3": "-fmi3"}


def run_ecos(
    instances: list[Instance],
    connections: list[Connection],
    record: dict[str, tuple[str, ...]],
    step: float = STEP,
    n_steps: int = N_STEPS,
) -> Results:
    """Run ``instances`` in an Ecos fixed-step simulation; record outputs after every step."""
    ecospy = require_module("ecospy", "the Ecos interop tests need ecospy and Debian's libtbb12")
    ecospy.EcosLib.set_log_level("err")

    out = {(i, v): np.empty(n_steps) for i, names in record.items() for v in names}
    with ecospy.EcosSimulationStructure() as structure:
        for inst in instances:
            structure.add_model(inst.name, str(inst.fmu))
        for c in connections:
            structure.make_real_connection(
                f"{c.source[0]}::{c.source[1]}", f"{c.sink[0]}::{c.sink[1]}"
            )
        start = {f"{inst.name}::{k}": v for inst in instances for k, v in inst.start.items()}
        assert structure.add_parameter_set("start", start), ecospy.EcosLib.get_last_error()
        with ecospy.EcosSimulation(structure=structure, step_size=step) as sim:
            assert sim.init(start_time=0, parameter_set="start"), ecospy.EcosLib.get_last_error()
            for k in range(n_steps):
                sim.step()
                for i, names in record.items():
                    for v in names:
                        out[i, v][k] = sim.get_real(f"{i}::{v}")
            assert np.isclose(sim.get_time(), n_steps * step, rtol=0, atol=1e-9)
            sim.terminate()
    return out


def _assert_agree(actual: Results, expected: Results) -> None:
    for key, ref in expected.items():
        scale = np.maximum(1.0, np.abs(ref))
        err = np.abs(actual[key] - ref) / scale
        assert err.max() <= TOLERANCE, (
            f"{key}: Ecos differs from fmpy by up to {np.abs(actual[key] - ref).max():.3e} "
            f"(first at step {int(np.argmax(err > TOLERANCE))})"
        )


def _single(fmus: dict[str, Path], plant: str, suffix: str) -> tuple[list[Instance], dict]:
    return [Instance(plant, fmus[plant + suffix], CASES[plant])], {plant: OUTPUTS[plant]}


def _chain(fmus: dict[str, Path], suffix: str) -> list[Instance]:
    return [
        Instance("stepper", fmus["StepperActuator" + suffix], CHAIN_STEPPER),
        Instance("bicycle", fmus["BicycleLateral" + suffix], CHAIN_BICYCLE),
    ]


@pytest.mark.parametrize("fmi", sorted(FMI_VARIANTS))
@pytest.mark.parametrize("plant", sorted(CASES))
def test_plant_in_ecos_matches_fmpy(built_fmus: dict[str, Path], plant: str, fmi: str) -> None:
    instances, record = _single(built_fmus, plant, FMI_VARIANTS[fmi])
    actual = run_ecos(instances, [], record)
    expected = run_fmpy(instances, [], record, ecos_grid())
    _assert_agree(actual, expected)
    # Not a trivial run: the outputs moved away from their initial values.
    assert any(np.ptp(series) > 1e-3 for series in expected.values())


@pytest.mark.parametrize("fmi", sorted(FMI_VARIANTS))
def test_stepper_to_bicycle_chain_in_ecos_matches_fmpy(
    built_fmus: dict[str, Path], fmi: str
) -> None:
    instances = _chain(built_fmus, FMI_VARIANTS[fmi])
    actual = run_ecos(instances, [CHAIN_CONNECTION], CHAIN_OUTPUTS)
    expected = run_fmpy(instances, [CHAIN_CONNECTION], CHAIN_OUTPUTS, ecos_grid())
    _assert_agree(actual, expected)
    # The bicycle really was steered by the stepper (its input is not left at the default 0).
    assert np.abs(expected["bicycle", "psi"]).max() > 1e-3


def measure(fmus: dict[str, Path]) -> dict[str, dict[str, float]]:
    """Max |Ecos - fmpy| per signal for every case (the table in docs/interop.md)."""
    runs = {}
    for fmi, suffix in sorted(FMI_VARIANTS.items()):
        for plant in sorted(CASES):
            runs[f"{fmi} {plant}"] = (*_single(fmus, plant, suffix), [])
        runs[f"{fmi} chain StepperActuator -> BicycleLateral"] = (
            _chain(fmus, suffix),
            CHAIN_OUTPUTS,
            [CHAIN_CONNECTION],
        )
    return {
        name: max_abs_differences(
            run_ecos(instances, connections, record),
            run_fmpy(instances, connections, record, ecos_grid()),
        )
        for name, (instances, record, connections) in runs.items()
    }


if __name__ == "__main__":  # pragma: no cover - prints the agreement table of docs/interop.md
    from cosim.fmubuild import build_all

    for case, diffs in measure({r.path.stem: r.path for r in build_all()}).items():
        print(f"Ecos  {case:45s}", "  ".join(f"{k} {v:.1e}" for k, v in diffs.items()))
