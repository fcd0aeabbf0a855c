"""The master algorithm on fake participants: ordering, delays, multi-rate, loops, NaN, init."""

import logging
import math

import numpy as np
import pytest
from fakes import FakeParticipant, SampledGain, integrator

from cosim.errors import AlgebraicLoopError, NonFiniteOutputError, StepSizeError
from cosim.master.algorithm import FixedStepAlgorithm
from cosim.master.connections import Connection, Endpoint
from cosim.master.execution import Execution
from cosim.observers import Recorder


def link(a, b, **kw):
    return Connection(Endpoint.parse(a), Endpoint.parse(b), **kw)


def run(participants, connections, stop, step=0.1, record=(), **kw):
    algorithm = FixedStepAlgorithm({p.name: p for p in participants}, connections, step,
                                   recorded={s.partition(".")[0]: [s.partition(".")[2]] for s in record}, **kw)
    recorder = Recorder(algorithm, list(record))
    Execution(algorithm, 0.0, stop, [recorder]).run()
    return algorithm, recorder.frame()


def loop(ordering):
    plant, ctrl = integrator(), SampledGain(k=0.5, r=1.0)
    return run([plant, ctrl], [link("plant.y", "ctrl.y"), link("ctrl.u", "plant.u")], 1.0,
               record=["plant.y", "ctrl.u"], ordering=ordering)


def test_gauss_seidel_runs_the_controller_first_and_applies_u_without_delay():
    algorithm, frame = loop("gauss-seidel")
    assert algorithm.order == ["ctrl", "plant"]  # derived from the graph, not declaration order
    # Exact recurrence of a sampled P controller on an integrator: y_{k+1} = y_k + h k (r - y_k)
    y, expected = 0.0, [0.0]
    for _ in range(10):
        y = y + 0.1 * 0.5 * (1.0 - y)
        expected.append(y)
    np.testing.assert_allclose(frame["plant.y"], expected, rtol=0, atol=1e-15)


def test_jacobi_adds_one_step_of_delay_on_the_controller_output():
    algorithm, frame = loop("jacobi")
    assert algorithm.order == ["plant", "ctrl"]
    # The plant uses u computed one step earlier: y_{k+1} = y_k + h u_{k-1}, u_k = k (r - y_k)
    y, u_prev, expected = 0.0, 0.0, [0.0]
    for _ in range(10):
        u = 0.5 * (1.0 - y)
        y = y + 0.1 * u_prev
        u_prev = u
        expected.append(y)
    np.testing.assert_allclose(frame["plant.y"], expected, rtol=0, atol=1e-15)


def test_time_points_are_exact_multiples_of_the_step():
    _, frame = loop("gauss-seidel")
    assert list(frame["time"]) == [k / 10 for k in range(11)]


def test_participant_at_twice_the_step_is_stepped_every_second_step():
    fast, slow = integrator("fast"), integrator("slow")
    algorithm = FixedStepAlgorithm({"fast": fast, "slow": slow}, [], 0.1, decimation={"slow": 2})
    Execution(algorithm, 0.0, 1.0).run()
    fast_steps = [c for c in fast.calls if c[0] == "do_step"]
    slow_steps = [c for c in slow.calls if c[0] == "do_step"]
    assert len(fast_steps) == 10 and len(slow_steps) == 5
    assert [round(t, 12) for _, t, _ in slow_steps] == [0.0, 0.2, 0.4, 0.6, 0.8]
    assert all(math.isclose(h, 0.2) for _, _, h in slow_steps)


@pytest.mark.parametrize("factor", [0, -1, 1.5, True])
def test_step_multiple_must_be_a_positive_integer(factor):
    with pytest.raises(StepSizeError, match="positive integer"):
        FixedStepAlgorithm({"p": integrator("p")}, [], 0.1, decimation={"p": factor})


def test_run_length_must_be_whole_steps():
    algorithm = FixedStepAlgorithm({"p": integrator("p")}, [], 0.1)
    with pytest.raises(StepSizeError, match="whole number of communication steps"):
        Execution(algorithm, 0.0, 1.05)


def test_algebraic_loop_is_reported_with_the_cycle():
    a = FakeParticipant("a", ["x"], ["y"], evaluate=lambda u, s: {"y": u["x"]}, feedthrough=("y",))
    b = FakeParticipant("b", ["x"], ["y"], evaluate=lambda u, s: {"y": u["x"]}, feedthrough=("y",))
    connections = [link("a.y", "b.x"), link("b.y", "a.x")]
    with pytest.raises(AlgebraicLoopError) as info:
        FixedStepAlgorithm({"a": a, "b": b}, connections, 0.1)
    message = str(info.value)
    assert "a.y -> b.x" in message and "b.y -> a.x" in message and "jacobi" in message
    # Jacobi has no algebraic loops: every connection is delayed by one step.
    FixedStepAlgorithm({"a": a, "b": b}, connections, 0.1, ordering="jacobi")


def test_loop_through_a_non_feedthrough_output_is_not_algebraic():
    a = FakeParticipant("a", ["x"], ["y"], evaluate=lambda u, s: {"y": u["x"]}, feedthrough=("y",))
    b = FakeParticipant("b", ["x"], ["y"])  # y does not depend on x within an instant
    algorithm = FixedStepAlgorithm({"b": b, "a": a}, [link("a.y", "b.x"), link("b.y", "a.x")], 0.1)
    assert algorithm.order == ["a", "b"]


def nan_source():
    return FakeParticipant("src", [], ["y"], step=lambda t, h, u, x: t + h,
                           evaluate=lambda u, x: {"y": float("nan") if x >= 0.5 - 1e-9 else x}, state=0.0)


def test_nan_output_fails_with_participant_variable_and_time():
    with pytest.raises(NonFiniteOutputError) as info:
        run([nan_source()], [], 1.0, record=["src.y"])
    assert info.value.participant == "src" and info.value.variable == "y"
    assert info.value.time == pytest.approx(0.5)


def test_nan_output_can_be_only_a_warning(caplog):
    with caplog.at_level(logging.WARNING, logger="cosim.master.algorithm"):
        _, frame = run([nan_source()], [], 1.0, record=["src.y"], nan_policy="warn")
    assert len(frame) == 11 and np.isnan(frame["src.y"].iloc[-1])
    assert sum("output 'y' is nan" in r.message for r in caplog.records) == 1  # once per variable


def test_initialisation_propagates_start_values_through_a_chain():
    # a.y = 3 (a parameter-like constant) -> b: y = 2 x -> c: y = x + 1; all feedthrough, acyclic
    a = FakeParticipant("a", [], ["y"], evaluate=lambda u, s: {"y": 3.0})
    b = FakeParticipant("b", ["x"], ["y"], evaluate=lambda u, s: {"y": 2 * u["x"]}, feedthrough=("y",))
    c = FakeParticipant("c", ["x"], ["y"], evaluate=lambda u, s: {"y": u["x"] + 1}, feedthrough=("y",))
    # Declared in reverse so that only propagation rounds (not the order) can get it right.
    participants = {"c": c, "b": b, "a": a}
    algorithm = FixedStepAlgorithm(participants, [link("a.y", "b.x"), link("b.y", "c.x")], 0.1,
                                   recorded={"c": ["y"]}, ordering="jacobi")
    algorithm.initialize(0.0, 1.0)
    assert c.buffers.outputs[0] == 7.0
    assert [call[0] for call in c.calls] == ["setup", "start"]


def test_unit_conversion_is_applied_on_transfer():
    src = FakeParticipant("src", [], ["v"], evaluate=lambda u, s: {"v": 10.0})
    dst = FakeParticipant("dst", ["v"], ["v2"], evaluate=lambda u, s: {"v2": u["v"]}, feedthrough=("v2",))
    _, frame = run([src, dst], [link("src.v", "dst.v", scale=3.6)], 0.2, record=["dst.v2"])
    assert frame["dst.v2"].iloc[-1] == pytest.approx(36.0)


def test_every_participant_is_terminated_even_when_one_fails():
    bad = FakeParticipant("bad", [], ["y"], step=lambda t, h, u, x: 1 / 0)
    good = integrator("good")
    with pytest.raises(ZeroDivisionError):
        run([good, bad], [], 1.0)
    assert ("terminate",) in good.calls and ("terminate",) in bad.calls


def test_step_profile_switches_exactly_on_the_grid_point():
    """0.7 + 0.1 is 0.7999999999999999 in floating point: a breakpoint at 0.8 s must still
    switch at the step that ends at t = 0.8 s (sources evaluate on the nanosecond grid)."""
    from cosim.participants.sources import Profile, SourceParticipant

    assert 0.7 + 0.1 < 0.8
    source = SourceParticipant("src", {"x": Profile([0.0, 0.8], [0.0, 1.0], "step")})
    _, frame = run([source], [], 1.0, record=["src.x"])
    assert frame.loc[frame["time"] == 0.8, "src.x"].item() == 1.0
    assert frame.loc[frame["time"] == 0.7, "src.x"].item() == 0.0


def test_a_slow_participant_publishes_its_outputs_only_when_their_time_is_reached():
    """A participant stepping 2 T_s from t_k computes its outputs at t_k + 2 T_s: consumers and
    the recorder must not see them at t_k + T_s (libcosim's decimation semantics)."""
    clock = FakeParticipant("clock", [], ["t"], step=lambda t, h, u, x: t + h, evaluate=lambda u, x: {"t": x},
                            state=0.0)
    seen = []
    probe = FakeParticipant("probe", ["t"], ["t_seen"], step=lambda t, h, u, x: seen.append((t, u["t"])) or x,
                            evaluate=lambda u, x: {"t_seen": u["t"]}, feedthrough=("t_seen",))
    algorithm = FixedStepAlgorithm({"clock": clock, "probe": probe}, [link("clock.t", "probe.t")], 0.1,
                                   decimation={"clock": 2}, recorded={"clock": ["t"]})
    recorder = Recorder(algorithm, ["clock.t"])
    Execution(algorithm, 0.0, 0.6, [recorder]).run()
    frame = recorder.frame()
    np.testing.assert_allclose(frame["clock.t"], [0.0, 0.0, 0.2, 0.2, 0.4, 0.4, 0.6], atol=1e-12)
    np.testing.assert_allclose([v for _, v in seen], [0.0, 0.0, 0.2, 0.2, 0.4, 0.4], atol=1e-12)


def test_a_controller_without_driven_inputs_still_runs_before_what_it_drives():
    from cosim.participants.controller import ControllerParticipant

    class Constant:
        inputs = ()
        sample_period = 0.1

        def __init__(self):
            from controllers.base import Signal
            self.outputs = (Signal("u"),)

        def reset(self):
            pass

        def step(self, t, inputs):
            return {"u": 1.0}

    plant = integrator()
    ctrl = ControllerParticipant("ctrl", Constant())
    algorithm, frame = run([plant, ctrl], [link("ctrl.u", "plant.u")], 0.3, record=["plant.y"])
    assert algorithm.order == ["ctrl", "plant"]
    np.testing.assert_allclose(frame["plant.y"], [0.0, 0.1, 0.2, 0.3])  # u = 1 from the first step on
