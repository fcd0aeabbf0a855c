"""Our FMI 2.0 co-simulation FMUs in libcosim (the Open Simulation Platform master, via libcosimpy).

libcosim imports FMI 1.0 / 2.0 co-simulation FMUs only, so the ``-fmi3`` variants are not run
here (``test_interop_ecos.py`` covers them). Each run is compared with the plain fmpy loop of
``interop_reference.run_fmpy``: same binaries, same step, same start values, same (Jacobi) order,
so the results must agree to round-off; see ``TOLERANCE``.

libcosim's fixed-step algorithm (``fixed_step_algorithm.cpp``): all simulators ``do_step`` from
``t_k``, then every connection copies the source's output to the sink's input, which the sink
sees in its next step (Jacobi). During initialization it runs setup, then rounds of
``do_iteration`` + transfer, so a sink starts with its source's initial output. Time is int64
nanoseconds (``cosim/time.hpp``): doStep gets ``t_k = k*step_ns / 1e9`` and
``h_k = t_{k+1} - t_k``, which is 0.01 only to within a few ulps; ``libcosim_grid`` reproduces
those doubles for the reference loop.

libcosimpy 0.0.6 bundles an FMI Library that logs "[error] Start attribute is required for this
causality, variability and initial combination" for every FMU that declares the independent
variable ``time`` (as ours and the Modelica Reference-FMUs do). That is FMI Library issue #21
(fixed upstream in PR #129): the FMI 2.0 standard forbids a start value there; parsing succeeds.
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
    uniform_grid,
)
from project import require_module

# Both runs execute the same compiled code with the same doubles (inputs, parameters,
# communication points, step sizes) in the same order, so they agree to the last bit (measured:
# 0.0). 1e-12 relative to max(1, |value|) leaves room only for a last-digit difference.
TOLERANCE = 1e-12


def libcosim_grid(step: float = STEP, n_steps: int = N_STEPS) -> Grid:
    """The ``(t_k, h_k)`` libcosim passes to doStep for a fixed step of ``step`` seconds."""
    step_ns = round(step * 1e9)
    times = [k * step_ns / 1e9 for k in range(n_steps + 1)]
    return [(times[k], times[k + 1] - times[k]) for k in range(n_steps)]


def run_libcosim(
    instances: list[Instance],
    connections: list[Connection],
    record: dict[str, tuple[str, ...]],
    step: float = STEP,
    n_steps: int = N_STEPS,
) -> Results:
    """Run ``instances`` in a libcosim fixed-step execution; record outputs after every step."""
    require_module("libcosimpy", "the libcosim interop tests need libcosimpy")
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.ERROR)
    execution = CosimExecution.from_step_size(step_size=round(step * 1e9))  # nanoseconds
    index: dict[str, int] = {}
    variables: dict[str, dict] = {}
    keep_alive = []
    for inst in instances:
        slave = CosimLocalSlave(fmu_path=str(inst.fmu), instance_name=inst.name)
        keep_alive.append(slave)
        index[inst.name] = execution.add_local_slave(local_slave=slave)
        assert index[inst.name] >= 0, f"libcosim could not load {inst.fmu}"
        variables[inst.name] = {
            v.name.decode(): v for v in execution.slave_variables(slave_index=index[inst.name])
        }
        for name, value in inst.start.items():
            var = variables[inst.name][name]
            kind = CosimVariableType(var.type)
            setter = {
                CosimVariableType.REAL: execution.real_initial_value,
                CosimVariableType.INTEGER: execution.integer_initial_value,
                CosimVariableType.BOOLEAN: execution.boolean_initial_value,
            }[kind]
            assert setter(index[inst.name], var.reference, value), f"{inst.name}.{name}"
    for c in connections:
        rc = execution.connect_real_variables(
            index[c.source[0]],
            variables[c.source[0]][c.source[1]].reference,
            index[c.sink[0]],
            variables[c.sink[0]][c.sink[1]].reference,
        )
        assert rc == 0, f"libcosim rejected the connection {c}"
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer=observer)

    out = {(i, v): np.empty(n_steps) for i, names in record.items() for v in names}
    refs = {i: [variables[i][v].reference for v in names] for i, names in record.items()}
    for k in range(n_steps):
        assert execution.step(), f"libcosim step {k} failed: {execution.status()}"
        for i, names in record.items():
            values = observer.last_real_values(slave_index=index[i], variable_references=refs[i])
            for v, value in zip(names, values):
                out[i, v][k] = value
    assert execution.status().current_time == n_steps * round(step * 1e9)
    return out


def _assert_agree(actual: Results, expected: Results) -> None:
    for key, ref in expected.items():
        scale = np.maximum(1.0, np.abs(ref))
        err = np.abs(actual[key] - ref) / scale
        assert err.max() <= TOLERANCE, (
            f"{key}: libcosim differs from fmpy by up to {np.abs(actual[key] - ref).max():.3e} "
            f"(first at step {int(np.argmax(err > TOLERANCE))})"
        )


def _single(fmus: dict[str, Path], plant: str) -> tuple[list[Instance], dict]:
    return [Instance(plant, fmus[plant], CASES[plant])], {plant: OUTPUTS[plant]}


def _chain(fmus: dict[str, Path]) -> list[Instance]:
    return [
        Instance("stepper", fmus["StepperActuator"], CHAIN_STEPPER),
        Instance("bicycle", fmus["BicycleLateral"], CHAIN_BICYCLE),
    ]


@pytest.mark.parametrize("plant", sorted(CASES))
def test_plant_in_libcosim_matches_fmpy(built_fmus: dict[str, Path], plant: str) -> None:
    instances, record = _single(built_fmus, plant)
    actual = run_libcosim(instances, [], record)
    expected = run_fmpy(instances, [], record, libcosim_grid())
    _assert_agree(actual, expected)
    # Not a trivial run: the outputs moved away from their initial values.
    assert any(np.ptp(series) > 1e-3 for series in expected.values())


def test_stepper_to_bicycle_chain_in_libcosim_matches_fmpy(built_fmus: dict[str, Path]) -> None:
    instances = _chain(built_fmus)
    actual = run_libcosim(instances, [CHAIN_CONNECTION], CHAIN_OUTPUTS)
    expected = run_fmpy(instances, [CHAIN_CONNECTION], CHAIN_OUTPUTS, libcosim_grid())
    _assert_agree(actual, expected)
    # The bicycle really was steered by the stepper (its input is not left at the default 0).
    assert np.abs(expected["bicycle", "psi"]).max() > 1e-3


def test_stepper_is_insensitive_to_step_size_round_off(built_fmus: dict[str, Path]) -> None:
    """libcosim's nanosecond clock passes h one ulp below 0.01 at some steps; the stepper's
    budget guard (BUDGET_EPS in model.c) must make that issue the same steps as the nominal h."""
    # 400 steps/s * 0.01 s = 4 steps per communication step, nominally.
    instances, record = _single(built_fmus, "StepperActuator")
    nominal = run_fmpy(instances, [], record, uniform_grid())
    in_libcosim = run_libcosim(instances, [], record)
    _assert_agree(in_libcosim, nominal)


def measure(fmus: dict[str, Path]) -> dict[str, dict[str, float]]:
    """Max |libcosim - fmpy| per signal for every case (the table in docs/interop.md)."""
    runs = {plant: (*_single(fmus, plant), []) for plant in sorted(CASES)}
    runs["chain StepperActuator -> BicycleLateral"] = (
        _chain(fmus),
        CHAIN_OUTPUTS,
        [CHAIN_CONNECTION],
    )
    return {
        name: max_abs_differences(
            run_libcosim(instances, connections, record),
            run_fmpy(instances, connections, record, libcosim_grid()),
        )
        for name, (instances, record, connections) in runs.items()
    }


if __name__ == "__main__":  # pragma: no cover - prints the agreement table of docs/interop.md
    from cosim.fmubuild import build_all

    for case, diffs in measure({r.path.stem: r.path for r in build_all()}).items():
        print(f"libcosim  {case:40s}", "  ".join(f"{k} {v:.1e}" for k, v in diffs.items()))
