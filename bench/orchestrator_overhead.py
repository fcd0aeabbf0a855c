"""Orchestrator overhead: the same FMU chain stepped by a plain fmpy loop, by cosim, by libcosim
and by Ecos, measured in one run.

The chain is ``StepperActuator.delta -> BicycleLateral.delta`` (FMI 2.0 Co-Simulation, the FMUs of
``cosim build-fmus``) with a constant commanded angle, 10,000 communication steps of 0.01 s.
Only the stepping loop is timed (instantiation and initialisation are not), best of
``--repeat`` runs. Reported: microseconds per macro step, per participant-step (divided by the two
FMUs) and the ratio to the plain fmpy loop.

* plain fmpy: ``FMU2Slave.setReal / doStep / getReal`` per FMU per step (fmpy's Python API);
* cosim: :class:`cosim.master.execution.Execution` over the FMU participants, with a constant source,
  Gauss-Seidel, recording ``actuator.delta``, ``plant.y`` and ``plant.psi`` every step;
* cosim (no recording): the same without an observer;
* libcosim: ``libcosimpy`` ``CosimExecution.step(n)`` with the two FMUs connected;
* Ecos: ``ecospy`` ``EcosSimulation.step(n)``.

A second table steps an algebraic loop: two ZooFeedthrough FMUs (zoo, FMI 2.0) connected
``a.y1 -> b.u1`` and ``b.y1 -> a.u1`` (y1 = k u1 + c, direct feedthrough) under Gauss-Seidel
with ``loops: delay`` (one connection carries the previous value) and ``loops: iterate``
(fixed-point iteration from saved FMU states, tolerance 1e-10), same steps: microseconds per step
and the mean number of iterations per step.

Run: ``python bench/orchestrator_overhead.py [--steps 10000] [--repeat 5]``
"""

from __future__ import annotations

import argparse
import textwrap
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
H = 0.01
DELTA_CMD = 0.05  # rad
PARAMS = {"actuator": {"gear_ratio": 5.0, "microsteps": 4}, "plant": {"vx": 15.0}}


def fmus():
    from cosim.fmubuild import build_all

    paths = {r.path.stem: r.path for r in build_all()}
    return paths["StepperActuator"], paths["BicycleLateral"]


def plain_fmpy(stepper, bicycle, steps):
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    slaves, vrs = [], []
    for path, name in ((stepper, "actuator"), (bicycle, "plant")):
        md = read_model_description(str(path))
        vr = {v.name: v.valueReference for v in md.modelVariables}
        slave = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)),
                          modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        slave.instantiate()
        slave.setupExperiment(startTime=0.0)
        for key, value in PARAMS[name].items():
            (slave.setInteger if isinstance(value, int) else slave.setReal)([vr[key]], [value])
        slave.enterInitializationMode()
        slave.exitInitializationMode()
        slaves.append(slave)
        vrs.append(vr)
    (act, plant), (avr, pvr) = slaves, vrs
    cmd, delta, outs = [avr["delta_cmd"]], [avr["delta"]], [pvr["y"], pvr["psi"]]
    pdelta = [pvr["delta"]]
    start = time.perf_counter()
    for k in range(steps):
        t = k * H
        d = act.getReal(delta)
        act.setReal(cmd, [DELTA_CMD])
        plant.setReal(pdelta, d)
        act.doStep(t, H)
        plant.doStep(t, H)
        plant.getReal(outs)
    elapsed = time.perf_counter() - start
    for s in slaves:
        s.terminate()
        s.freeInstance()
    return elapsed


def _time_steps(algorithm, steps, observers=()):
    """Seconds for ``steps`` macro steps of ``algorithm`` (initialisation and termination untimed)."""
    from cosim.master.execution import Execution

    execution = Execution(algorithm, 0.0, steps * H, list(observers))
    execution.initialize()
    start = time.perf_counter()
    for _ in range(steps):
        execution.step()
    elapsed = time.perf_counter() - start
    algorithm.terminate()
    return elapsed


def cosim_run(stepper, bicycle, steps, record=True):
    from cosim.master.algorithm import FixedStepAlgorithm
    from cosim.observers import Recorder
    from cosim.scenario import parse_run_text
    from cosim.system import build_system

    text = textwrap.dedent(f"""\
        time: {{stop: {steps * H}, step: {H}}}
        participants:
          cmd: {{source: {{delta_cmd: {{profile: constant, value: {DELTA_CMD}, unit: rad}}}}}}
          actuator: {{fmu: "{stepper}", parameters: {PARAMS['actuator']}}}
          plant: {{fmu: "{bicycle}", parameters: {PARAMS['plant']}}}
        connections:
          - {{from: cmd.delta_cmd, to: actuator.delta_cmd}}
          - {{from: actuator.delta, to: plant.delta}}
        record: [actuator.delta, plant.y, plant.psi]
        """)
    system = build_system(parse_run_text(text, "bench.yaml"))
    recorded = {"actuator": ["delta"], "plant": ["y", "psi"]}
    algorithm = FixedStepAlgorithm(system.participants, system.connections, H, system.decimation, recorded)
    observers = [Recorder(algorithm, system.recorded, chunk_rows=1000)] if record else []
    return _time_steps(algorithm, steps, observers)


def loop_run(policy: str, steps: int) -> tuple[float, float]:
    """(seconds for the stepping loop, mean iterations per step) of the algebraic-loop pair."""
    from cosim.fmubuild import build_all
    from cosim.scenario import parse_run_text
    from cosim.system import build_system

    fmu = next(r.path for r in build_all() if r.path.stem == "ZooFeedthrough")
    text = textwrap.dedent(f"""\
        time: {{stop: {steps * H}, step: {H}}}
        loops: {policy}
        participants:
          a: {{fmu: "{fmu}", parameters: {{k: 0.5, c: 1.0}}}}
          b: {{fmu: "{fmu}", parameters: {{k: -0.4, c: 2.0}}}}
        connections:
          - {{from: a.y1, to: b.u1}}
          - {{from: b.y1, to: a.u1}}
        """)
    system = build_system(parse_run_text(text, "loop.yaml"))
    algorithm = system.algorithm()
    elapsed = _time_steps(algorithm, steps)
    stats = algorithm.loop_iterations
    return elapsed, (stats["iterations"] / stats["steps"] if stats["steps"] else 1.0)


def libcosim_run(stepper, bicycle, steps):
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.ERROR)

    ex = CosimExecution.from_step_size(step_size=int(round(H * 1e9)))
    ids = {}
    for path, name in ((stepper, "actuator"), (bicycle, "plant")):
        ids[name] = ex.add_local_slave(local_slave=CosimLocalSlave(fmu_path=str(path), instance_name=name))
    vr = {name: {v.name.decode(): v.reference for v in ex.slave_variables(i)} for name, i in ids.items()}
    for name, values in PARAMS.items():
        for key, value in values.items():
            setter = ex.integer_initial_value if isinstance(value, int) else ex.real_initial_value
            setter(ids[name], vr[name][key], value)
    ex.real_initial_value(ids["actuator"], vr["actuator"]["delta_cmd"], DELTA_CMD)
    ex.connect_real_variables(ids["actuator"], vr["actuator"]["delta"], ids["plant"], vr["plant"]["delta"])
    ex.step()  # initialise (first step) outside the timed loop
    start = time.perf_counter()
    ex.step(steps - 1)
    elapsed = (time.perf_counter() - start) * steps / (steps - 1)
    return elapsed


def libcosim_ssp_run(stepper, bicycle, steps, worker_threads: int | None):
    """libcosim from an SSP of the same chain, with ``numWorkerThreads`` in the SSD's OSP annotation
    (libcosimpy's API sets no thread count; its fixed-step algorithm then uses a thread pool)."""
    import re
    import tempfile
    import zipfile

    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

    from cosim.export.ssp import export_ssp

    log_output_level(CosimLogLevel.ERROR)
    folder = Path(tempfile.mkdtemp(prefix="bench-libcosim-"))
    run_file = folder / "chain.yaml"
    import yaml

    run_file.write_text(yaml.safe_dump({
        "time": {"stop": steps * H, "step": H},
        "participants": {"actuator": {"fmu": str(stepper), "parameters": {**PARAMS["actuator"], "delta_cmd": DELTA_CMD}},
                         "plant": {"fmu": str(bicycle), "parameters": PARAMS["plant"]}},
        "connections": [{"from": "actuator.delta", "to": "plant.delta"}],
    }))
    ssp = export_ssp(run_file, folder / "chain.ssp").path
    if worker_threads is not None:
        patched = folder / "chain_threads.ssp"
        with zipfile.ZipFile(ssp) as source, zipfile.ZipFile(patched, "w") as target:
            for item in source.namelist():
                data = source.read(item)
                if item == "SystemStructure.ssd":
                    data = re.sub(rb"(<osp:FixedStepAlgorithm )", rb'\1numWorkerThreads="%d" ' % worker_threads, data)
                target.writestr(item, data)
        ssp = patched
    ex = CosimExecution.from_ssp_file(str(ssp))
    ex.step()  # initialise (first step) outside the timed loop
    start = time.perf_counter()
    ex.step(steps - 1)
    return (time.perf_counter() - start) * steps / (steps - 1)


def ecos_run(stepper, bicycle, steps):
    from ecospy import EcosSimulation, EcosSimulationStructure

    with EcosSimulationStructure() as ss:
        ss.add_model("actuator", str(stepper))
        ss.add_model("plant", str(bicycle))
        ss.make_real_connection("actuator::delta", "plant::delta")
        params = {f"{n}::{k}": v for n, values in PARAMS.items() for k, v in values.items()}
        params["actuator::delta_cmd"] = DELTA_CMD
        ss.add_parameter_set("start", params)
        with EcosSimulation(structure=ss, step_size=H) as sim:
            sim.init(start_time=0.0, parameter_set="start")
            start = time.perf_counter()
            sim.step(steps)
            elapsed = time.perf_counter() - start
            sim.terminate()
    return elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--steps", type=int, default=10_000)
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    import logging

    logging.getLogger("cosim").setLevel(logging.ERROR)  # the loop policies' warnings, once per run
    stepper, bicycle = fmus()
    runners = [
        ("plain fmpy loop", lambda: plain_fmpy(stepper, bicycle, args.steps)),
        ("cosim", lambda: cosim_run(stepper, bicycle, args.steps)),
        ("cosim (no recording)", lambda: cosim_run(stepper, bicycle, args.steps, record=False)),
        ("libcosim (libcosimpy API, default thread pool)", lambda: libcosim_run(stepper, bicycle, args.steps)),
        ("libcosim (SSP, numWorkerThreads=0)", lambda: libcosim_ssp_run(stepper, bicycle, args.steps, 0)),
        ("Ecos (ecospy)", lambda: ecos_run(stepper, bicycle, args.steps)),
    ]
    results = {}
    for name, runner in runners:
        try:
            results[name] = min(runner() for _ in range(args.repeat))
        except ImportError as exc:
            results[name] = None
            print(f"# {name}: not available ({exc})")
    base = results["plain fmpy loop"]
    print(f"\nStepperActuator -> BicycleLateral (FMI 2.0 CS), {args.steps} steps of {H} s, "
          f"best of {args.repeat}\n")
    print("| master | us / step | us / participant-step | ratio to plain fmpy |")
    print("|---|---:|---:|---:|")
    for name, elapsed in results.items():
        if elapsed is None:
            print(f"| {name} | n/a | n/a | n/a |")
            continue
        per_step = elapsed / args.steps * 1e6
        print(f"| {name} | {per_step:.2f} | {per_step / 2:.2f} | {elapsed / base:.2f} |")
    print(f"\nAlgebraic loop of two ZooFeedthrough FMUs (FMI 2.0 CS), {args.steps} steps of {H} s, "
          f"best of {args.repeat}\n")
    print("| loops | us / step | iterations / step | ratio to delay |")
    print("|---|---:|---:|---:|")
    loops = {policy: min((loop_run(policy, args.steps) for _ in range(args.repeat)), key=lambda r: r[0])
             for policy in ("delay", "iterate")}
    for policy, (elapsed, iterations) in loops.items():
        print(f"| {policy} | {elapsed / args.steps * 1e6:.2f} | {iterations:.2f} | "
              f"{elapsed / loops['delay'][0]:.2f} |")


if __name__ == "__main__":
    main()
