"""Orchestrator overhead: the same FMUs stepped by a plain fmpy loop, by cosim's Python and
compiled loops, by libcosim and by Ecos, measured in one run.

Two chains of FMI 2.0 Co-Simulation FMUs (``cosim build-fmus``), 10,000 communication steps of
0.01 s, every input given as a start value (no signal source, so that every master steps FMUs only):

* ``VanDerPol -> Feedthrough``: ``ZooVanDerPol.x0 -> ZooTypes.real_in`` (the zoo's oscillator and
  its feedthrough of every type), the Reference-FMUs pair the C++ masters are benchmarked with;
* ``StepperActuator -> BicycleLateral``: ``actuator.delta -> plant.delta``.

Only the stepping loop is timed (instantiation and initialisation are not), best of ``--repeat``
runs: microseconds per macro step, per participant-step (divided by the two FMUs) and the ratio to
the plain fmpy loop. Masters:

* plain fmpy: ``FMU2Slave.getReal / setReal / doStep`` per FMU per step (fmpy's Python API);
* bare ctypes: the FMI functions called through ctypes with preallocated arguments (the floor of
  any master that makes its calls from Python);
* cosim, Python loop (``COSIM_LOOP=python``) and compiled loop (``fmus/loop/cosim_loop.c``):
  :class:`cosim.master.execution.Execution`, Gauss-Seidel, recording the chain's outputs every
  step (and without recording);
* libcosim: ``libcosimpy`` from an SSP of the chain with ``numWorkerThreads=0`` (no thread pool)
  and through libcosimpy's API (its fixed-step algorithm then uses its default thread pool);
* Ecos: ``ecospy`` ``EcosSimulation.step(n)``.

A second table records typed outputs of the VanDerPol pair: Float64 only, then also the Int32 and
Boolean counters ``echo.steps`` and ``echo.flag``, in both loops. A third steps an algebraic loop:
two ZooFeedthrough FMUs (zoo, FMI 2.0) connected ``a.y1 -> b.u1`` and ``b.y1 -> a.u1`` (y1 = k u1
+ c, direct feedthrough) under Gauss-Seidel with ``loops: delay`` and ``loops: iterate``
(fixed-point iteration from saved FMU states, tolerance 1e-10).

Run: ``python bench/orchestrator_overhead.py [--steps 10000] [--repeat 5]``
"""

from __future__ import annotations

import argparse
import ctypes
import os
import textwrap
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
H = 0.01


@dataclass
class Chain:
    """Two FMUs, one connection, start values and the recorded outputs."""

    label: str
    fmus: dict[str, Path]  # instance -> FMU
    params: dict[str, dict]  # instance -> start values
    connection: tuple[str, str]  # "a.y", "b.u"
    recorded: list[str]
    typed: list[str]  # outputs that are not Float64 (the typed-recording table)


def chains() -> list[Chain]:
    from cosim.fmubuild import build_all

    paths = {r.path.stem: r.path for r in build_all()}
    return [
        Chain("VanDerPol -> Feedthrough (zoo, FMI 2.0 CS)", {"osc": paths["ZooVanDerPol"], "ft": paths["ZooFeedthrough"]},
              {"osc": {"mu": 1.0}, "ft": {"k": 1.0, "c": 0.0}}, ("osc.x0", "ft.u1"), ["osc.x0", "osc.x1", "ft.y1"], []),
        Chain("StepperActuator -> BicycleLateral (FMI 2.0 CS)",
              {"actuator": paths["StepperActuator"], "plant": paths["BicycleLateral"]},
              {"actuator": {"gear_ratio": 5.0, "microsteps": 4, "delta_cmd": 0.05}, "plant": {"vx": 15.0}},
              ("actuator.delta", "plant.delta"), ["actuator.delta", "plant.y", "plant.psi"], []),
    ]


def typed_chain() -> Chain:
    """The oscillator into ZooTypes (a feedthrough of every type, with Int32 / Boolean counters):
    cosim only (libcosim's SSP reader stops at its Enumeration variables)."""
    from cosim.fmubuild import build_all

    paths = {r.path.stem: r.path for r in build_all()}
    return Chain("VanDerPol -> ZooTypes (zoo, FMI 2.0 CS)", {"osc": paths["ZooVanDerPol"], "echo": paths["ZooTypes"]},
                 {"osc": {"mu": 1.0}, "echo": {}}, ("osc.x0", "echo.real_in"), ["osc.x0", "osc.x1", "echo.real_out"],
                 ["echo.steps", "echo.flag"])


def _slaves(chain: Chain):
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    slaves, vrs = {}, {}
    for name, path in chain.fmus.items():
        md = read_model_description(str(path))
        vr = {v.name: v.valueReference for v in md.modelVariables}
        slave = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)),
                          modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        slave.instantiate()
        slave.setupExperiment(startTime=0.0)
        for key, value in chain.params[name].items():
            (slave.setInteger if isinstance(value, int) else slave.setReal)([vr[key]], [value])
        slave.enterInitializationMode()
        slave.exitInitializationMode()
        slaves[name], vrs[name] = slave, vr
    return slaves, vrs


def _ends(chain: Chain):
    (a, y), (b, u) = (end.split(".", 1) for end in chain.connection)
    return a, y, b, u


def plain_fmpy(chain: Chain, steps: int) -> float:
    slaves, vrs = _slaves(chain)
    a, y, b, u = _ends(chain)
    source, target = slaves[a], slaves[b]
    out, into = [vrs[a][y]], [vrs[b][u]]
    recorded = [(slaves[s.split(".")[0]], [vrs[s.split(".")[0]][s.split(".", 1)[1]]]) for s in chain.recorded]
    start = time.perf_counter()
    for k in range(steps):
        t = k * H
        target.setReal(into, source.getReal(out))
        source.doStep(t, H)
        target.doStep(t, H)
        for slave, refs in recorded:
            slave.getReal(refs)
    elapsed = time.perf_counter() - start
    for slave in slaves.values():
        slave.terminate()
        slave.freeInstance()
    return elapsed


def bare_ctypes(chain: Chain, steps: int) -> float:
    """The floor of a Python master: get, set and doStep through ctypes, arguments preallocated."""
    slaves, vrs = _slaves(chain)
    a, y, b, u = _ends(chain)
    source, target = slaves[a], slaves[b]
    value = (ctypes.c_double * 1)()
    out_vr, in_vr = (ctypes.c_uint * 1)(vrs[a][y]), (ctypes.c_uint * 1)(vrs[b][u])
    get_s, set_t = source._functions["fmi2GetReal"], target._functions["fmi2SetReal"]
    step_s, step_t = source._functions["fmi2DoStep"], target._functions["fmi2DoStep"]
    cs, ct = source.component, target.component
    start = time.perf_counter()
    for k in range(steps):
        t = k * H
        get_s(cs, out_vr, 1, value)
        set_t(ct, in_vr, 1, value)
        step_s(cs, t, H, 1)
        step_t(ct, t, H, 1)
    elapsed = time.perf_counter() - start
    for slave in slaves.values():
        slave.terminate()
        slave.freeInstance()
    return elapsed


def _time_steps(algorithm, steps, observers=(), loop="python"):
    """Seconds for ``steps`` macro steps of ``algorithm`` (initialisation and termination untimed)
    in the Python loop or the compiled one."""
    from cosim.master import compiled
    from cosim.master.execution import Execution

    execution = Execution(algorithm, 0.0, steps * H, list(observers))
    execution.initialize()
    start = time.perf_counter()
    if loop == "compiled":
        os.environ[compiled.ENV] = "compiled"
        engine, _ = compiled.plan(algorithm, execution.observers, [], execution.start_ticks, execution.step_ticks,
                                  execution.total_steps)
        engine.run(execution, None)
    else:
        for _ in range(steps):
            execution.step()
    elapsed = time.perf_counter() - start
    assert execution.step_count == steps  # noqa: S101 - the benchmark measured what it says
    algorithm.terminate()
    return elapsed


def _run_text(chain: Chain, steps: int) -> str:
    lines = [f"time: {{stop: {steps * H}, step: {H}}}", "participants:"]
    for name, path in chain.fmus.items():
        lines.append(f'  {name}: {{fmu: "{path}", parameters: {chain.params[name] or {}}}}')
    lines += ["connections:", f"  - {{from: {chain.connection[0]}, to: {chain.connection[1]}}}"]
    return "\n".join(lines) + "\n"


def cosim_run(chain: Chain, steps: int, loop: str, record: list[str] | None = None) -> float:
    from cosim.master.algorithm import FixedStepAlgorithm
    from cosim.master.connections import split_signal
    from cosim.observers import Recorder
    from cosim.scenario import parse_run_text
    from cosim.system import build_system

    system = build_system(parse_run_text(_run_text(chain, steps), "bench.yaml"))
    signals = record if record is not None else []
    by_participant: dict[str, list[str]] = {}
    for signal in signals:
        participant, variable = split_signal(signal)
        by_participant.setdefault(participant, []).append(variable)
    algorithm = FixedStepAlgorithm(system.participants, system.connections, H, system.decimation, by_participant)
    types = {s: system.participants[s.split(".")[0]].outputs[s.split(".", 1)[1]].fmi_type for s in signals}
    observers = [Recorder(algorithm, signals, chunk_rows=1000, types=types)] if signals else []
    return _time_steps(algorithm, steps, observers, loop)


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


def libcosim_api_run(chain: Chain, steps: int) -> float:
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.ERROR)
    ex = CosimExecution.from_step_size(step_size=int(round(H * 1e9)))
    ids = {name: ex.add_local_slave(local_slave=CosimLocalSlave(fmu_path=str(path), instance_name=name))
           for name, path in chain.fmus.items()}
    vr = {name: {v.name.decode(): v.reference for v in ex.slave_variables(i)} for name, i in ids.items()}
    for name, values in chain.params.items():
        for key, value in values.items():
            setter = ex.integer_initial_value if isinstance(value, int) else ex.real_initial_value
            setter(ids[name], vr[name][key], value)
    a, y, b, u = _ends(chain)
    ex.connect_real_variables(ids[a], vr[a][y], ids[b], vr[b][u])
    ex.step()  # initialise (first step) outside the timed loop
    start = time.perf_counter()
    ex.step(steps - 1)
    return (time.perf_counter() - start) * steps / (steps - 1)


def libcosim_ssp_run(chain: Chain, steps: int, worker_threads: int = 0) -> float:
    """libcosim from an SSP of the chain, with ``numWorkerThreads`` in the SSD's OSP annotation
    (libcosimpy's API sets no thread count; its fixed-step algorithm then uses a thread pool)."""
    import re
    import tempfile
    import zipfile

    import yaml
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

    from cosim.export.ssp import export_ssp

    log_output_level(CosimLogLevel.ERROR)
    folder = Path(tempfile.mkdtemp(prefix="bench-libcosim-"))
    run_file = folder / "chain.yaml"
    run_file.write_text(yaml.safe_dump({
        "time": {"stop": steps * H, "step": H},
        "participants": {name: {"fmu": str(path), "parameters": chain.params[name] or {}}
                         for name, path in chain.fmus.items()},
        "connections": [{"from": chain.connection[0], "to": chain.connection[1]}],
    }))
    ssp = export_ssp(run_file, folder / "chain.ssp").path
    patched = folder / "chain_threads.ssp"
    with zipfile.ZipFile(ssp) as source, zipfile.ZipFile(patched, "w") as target:
        for item in source.namelist():
            data = source.read(item)
            if item == "SystemStructure.ssd":
                data = re.sub(rb"(<osp:FixedStepAlgorithm )", rb'\1numWorkerThreads="%d" ' % worker_threads, data)
            target.writestr(item, data)
    ex = CosimExecution.from_ssp_file(str(patched))
    ex.step()  # initialise (first step) outside the timed loop
    start = time.perf_counter()
    ex.step(steps - 1)
    return (time.perf_counter() - start) * steps / (steps - 1)


def ecos_run(chain: Chain, steps: int) -> float:
    from ecospy import EcosSimulation, EcosSimulationStructure

    with EcosSimulationStructure() as ss:
        for name, path in chain.fmus.items():
            ss.add_model(name, str(path))
        ss.make_real_connection(*(end.replace(".", "::", 1) for end in chain.connection))
        params = {f"{n}::{k}": v for n, values in chain.params.items() for k, v in values.items()}
        if params:
            ss.add_parameter_set("start", params)
        with EcosSimulation(structure=ss, step_size=H) as sim:
            sim.init(start_time=0.0, parameter_set="start" if params else None)
            start = time.perf_counter()
            sim.step(steps)
            elapsed = time.perf_counter() - start
            sim.terminate()
    return elapsed


def _best(runner, repeat: int):
    try:
        return min(runner() for _ in range(repeat))
    except ImportError as exc:
        print(f"# not available: {exc}")
        return None


def _table(title: str, header: str, rows: list[tuple[str, float | None]], base: float, steps: int) -> None:
    print(f"\n{title}\n")
    print(f"| {header} | us / step | us / participant-step | ratio to plain fmpy |")
    print("|---|---:|---:|---:|")
    for name, elapsed in rows:
        if elapsed is None:
            print(f"| {name} | n/a | n/a | n/a |")
            continue
        per_step = elapsed / steps * 1e6
        print(f"| {name} | {per_step:.2f} | {per_step / 2:.2f} | {elapsed / base:.3f} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--steps", type=int, default=10_000)
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    import logging

    logging.getLogger("cosim").setLevel(logging.ERROR)  # the loop policies' warnings, once per run
    n, repeat = args.steps, args.repeat
    for chain in chains():
        runners = [
            ("plain fmpy loop", lambda: plain_fmpy(chain, n)),
            ("bare ctypes calls from Python", lambda: bare_ctypes(chain, n)),
            ("cosim, Python loop", lambda: cosim_run(chain, n, "python", chain.recorded)),
            ("cosim, Python loop, no recording", lambda: cosim_run(chain, n, "python")),
            ("cosim, compiled loop", lambda: cosim_run(chain, n, "compiled", chain.recorded)),
            ("cosim, compiled loop, no recording", lambda: cosim_run(chain, n, "compiled")),
            ("libcosim (SSP, numWorkerThreads=0)", lambda: libcosim_ssp_run(chain, n, 0)),
            ("libcosim (libcosimpy API, default thread pool)", lambda: libcosim_api_run(chain, n)),
            ("Ecos (ecospy)", lambda: ecos_run(chain, n)),
        ]
        # interleaved: every master once per round, so that drifts of the machine hit all alike
        best: dict[str, float | None] = {name: None for name, _ in runners}
        for _ in range(repeat):
            for name, runner in runners:
                value = _best(runner, 1) if best[name] is not None or _ == 0 else None
                if value is not None:
                    best[name] = value if best[name] is None else min(best[name], value)
        _table(f"{chain.label}, {n} steps of {H} s, best of {repeat}", "master", list(best.items()),
               best["plain fmpy loop"], n)
    for chain in [typed_chain()]:
        if chain.typed:
            typed_rows = []
            for loop in ("python", "compiled"):
                for label, signals in (("Float64 outputs", chain.recorded),
                                       ("+ Int32 and Boolean outputs", chain.recorded + chain.typed)):
                    typed_rows.append((f"cosim, {loop} loop, recording {label}",
                                       min(cosim_run(chain, n, loop, signals) for _ in range(repeat))))
            base = min(plain_fmpy(chain, n) for _ in range(repeat))
            _table(f"Recording typed outputs: {chain.label}", "recording", typed_rows, base, n)
    print(f"\nAlgebraic loop of two ZooFeedthrough FMUs (FMI 2.0 CS), {n} steps of {H} s, best of {repeat}\n")
    print("| loops | us / step | iterations / step | ratio to delay |")
    print("|---|---:|---:|---:|")
    loops = {policy: min((loop_run(policy, n) for _ in range(repeat)), key=lambda r: r[0])
             for policy in ("delay", "iterate")}
    for policy, (elapsed, iterations) in loops.items():
        print(f"| {policy} | {elapsed / n * 1e6:.2f} | {iterations:.2f} | "
              f"{elapsed / loops['delay'][0]:.2f} |")


if __name__ == "__main__":
    main()
