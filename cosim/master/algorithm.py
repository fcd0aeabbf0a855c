"""The fixed-step master algorithm: who steps when, in which order, and how values move.

Time is a communication step ``T_s`` and integer step counts (see :mod:`cosim.master.time`).
Participant ``p`` has a decimation factor ``n_p`` (its step is ``n_p T_s``); at macro step
``k`` it steps from ``t_k`` by ``n_p T_s`` when ``k mod n_p = 0`` (multi-rate, as libcosim's
fixed-step algorithm). Its inputs are written just before it steps.

Orderings
---------
``jacobi``
    Every participant due at ``t_k`` steps with inputs taken from the outputs at ``t_k``;
    values move after all steps. Every connection carries one communication step of delay
    for outputs computed in a step (controllers). This is libcosim's and Ecos' behaviour.
``gauss-seidel``
    Participants step one after another. A connection out of an output with *direct
    feedthrough* (an output that depends, within the time instant, on an input that is driven:
    from the FMU's ModelStructure, and every output of a controller) carries the value its source
    has just computed in this macro step, so its source steps first; every other connection
    carries the value at ``t_k``. The order is a topological sort of the feedthrough
    connections; a cycle of dependencies per variable is an algebraic loop, refused, delayed or
    iterated as the loop policy says (:mod:`cosim.master.loops`). A controller in a loop with a
    plant thus applies ``u_k = f(y(t_k))`` on ``[t_k, t_k+1)``.

Initialisation (after every participant's ``setup``, i.e. in initialisation mode) propagates
values along all connections, in order, as many rounds as there are participants, so start
values and parameters reach every input before the first step.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from cosim.errors import (
    AlgebraicLoopError,
    NonFiniteInputError,
    NonFiniteOutputError,
    StepSizeError,
    TerminationRequested,
)
from cosim.master.connections import Connection
from cosim.master.loops import LoopPolicy, OrderPlan, plan_order, stepping_units
from cosim.master.participant import Participant

Ordering = Literal["gauss-seidel", "jacobi"]
NaNPolicy = Literal["fail", "warn"]

log = logging.getLogger("cosim.master.algorithm")


@dataclass(frozen=True)
class Transfer:
    """Copy ``target.inputs[ti] = scale * source.outputs[si] + offset`` (Real to Real)."""

    source: int
    source_index: int
    target: int
    target_index: int
    scale: float
    offset: float


@dataclass(frozen=True)
class ValueTransfer:
    """Copy a value that is not Real to Real (or between the lanes): ``target[ti] = cast(source[si])``.

    ``source_lane`` / ``target_lane`` are ``"real"`` or ``"value"`` (:class:`Buffers`); ``cast``
    converts between kinds (``convert:`` real / integer / boolean of the connection), then
    ``scale`` and ``offset`` apply when the target is Real.
    """

    source: int
    source_lane: str
    source_index: int
    target: int
    target_lane: str
    target_index: int
    cast: Callable[[object], object] | None
    scale: float = 1.0
    offset: float = 0.0


def _round_half_away(x: float) -> int:
    return int(math.floor(abs(x) + 0.5)) * (1 if x >= 0 else -1)


CASTS: dict[str | None, Callable[[object], object] | None] = {
    None: None,
    "real": float,
    "integer": lambda x: _round_half_away(x) if isinstance(x, float) else int(x),
    "boolean": lambda x: bool(x != 0),
}


def _mapped(pairs: tuple, then: Callable[[object], object] | None) -> Callable[[object], object]:
    """A value map (SSP's Boolean / Integer / Enumeration mapping transformations): mapped values
    are replaced, others passed on. Booleans and integers in the Float lane arrive as floats, and
    ``1.0``, ``1`` and ``True`` are one key of a dict."""
    table = dict(pairs)

    def convert(value):
        value = table.get(value, value)
        return then(value) if then is not None else value
    return convert


@dataclass
class _Block:
    """Participants iterated together (``loops: iterate``): ``members`` as (index, participant) in
    stepping order, ``torn`` the Real transfers whose targets take the iterated values."""

    members: list[tuple[int, Participant]]
    torn: list[tuple[Transfer, str]]


class FixedStepAlgorithm:
    """Steps participants at integer multiples of ``base_step`` and moves values between them.

    Parameters
    ----------
    participants : name -> participant, in declaration order.
    connections : resolved connections (unit conversions filled in).
    base_step : the communication step T_s [s].
    decimation : name -> integer step multiple (default 1).
    recorded : name -> outputs to expose for observers in addition to the connected ones.
    ordering : ``"gauss-seidel"`` (default) or ``"jacobi"``.
    nan_policy : ``"fail"`` raises :class:`NonFiniteOutputError` on a NaN/inf output,
        ``"warn"`` logs it once per variable and goes on.
    """

    def __init__(self, participants: Mapping[str, Participant], connections: Sequence[Connection],
                 base_step: float, decimation: Mapping[str, int] | None = None,
                 recorded: Mapping[str, Sequence[str]] | None = None,
                 ordering: Ordering = "gauss-seidel", nan_policy: NaNPolicy = "fail",
                 loops: LoopPolicy | None = None):
        if ordering not in ("gauss-seidel", "jacobi"):
            raise ValueError(f"ordering must be 'gauss-seidel' or 'jacobi', got {ordering!r}")
        if nan_policy not in ("fail", "warn"):
            raise ValueError(f"nan_policy must be 'fail' or 'warn', got {nan_policy!r}")
        self.participants = dict(participants)
        self.names = list(self.participants)
        self.base_step = base_step
        self.ordering = ordering
        self.nan_policy = nan_policy
        self.decimation = {n: 1 for n in self.names}
        for name, factor in (decimation or {}).items():
            if not isinstance(factor, int) or isinstance(factor, bool) or factor < 1:
                raise StepSizeError(f"participant '{name}': step multiple must be a positive integer, got {factor!r}")
            self.decimation[name] = factor
        self.connections = list(connections)
        self.loops = loops or LoopPolicy()
        self.loop_plan: OrderPlan | None = None
        self.loop_iterations = {"steps": 0, "iterations": 0, "max": 0}  # of the iterated blocks
        self._expose(recorded or {})
        self.order = self._order()
        self._warned: set[tuple[str, str]] = set()
        self.termination: TerminationRequested | None = None
        self.clock: Callable[[int], float] | None = None  # step index -> communication point [s]

    # -- plan -----------------------------------------------------------------------------------

    def _expose(self, recorded: Mapping[str, Sequence[str]]) -> None:
        inputs: dict[str, list[str]] = {n: [] for n in self.names}
        outputs: dict[str, list[str]] = {n: [] for n in self.names}
        for c in self.connections:
            inputs[c.target.participant].append(c.target.variable)
            if c.source.variable not in outputs[c.source.participant]:
                outputs[c.source.participant].append(c.source.variable)
        for name, variables in recorded.items():
            for variable in variables:
                if variable not in outputs[name]:
                    outputs[name].append(variable)
        self.exposed_inputs = inputs
        self.exposed_outputs = outputs
        for name, participant in self.participants.items():
            participant.expose(inputs[name], outputs[name])

    def _order(self) -> list[str]:
        if self.ordering == "jacobi":
            self._immediate = set()
            return list(self.names)
        plan = plan_order(self.names, self.participants, self.connections, self.exposed_inputs, self.loops)
        self.loop_plan = plan
        self._immediate = plan.immediate
        named = set(self.loops.break_at) if self.loops is not None else set()
        for label, why in plan.delayed.items():
            if label in named:  # where the run file said to break it: no surprise to warn about
                log.info("algebraic loop: connection %s %s, as the run file names it", label, why)
            elif why.startswith("breaks") or why.startswith("torn"):
                log.warning("algebraic loop: connection %s %s", label, why)
            else:
                log.info("connection %s carries the previous step's value: %s", label, why)
        self._check_blocks(plan)
        return plan.order

    def _check_blocks(self, plan: OrderPlan) -> None:
        """What ``loops: iterate`` needs, refused before the run: members that can save and restore
        their state, stepping every macro step, and torn connections between Float values."""
        for members, torn in plan.blocks:
            for name in members:
                participant = self.participants[name]
                why = getattr(participant, "state_problem", lambda: "it cannot save and restore its state")()
                if why:
                    raise AlgebraicLoopError(f"loops: iterate needs every participant of the loop to save and "
                                             f"restore its state; '{name}' cannot: {why}. Use 'loops: delay'")
                if self.decimation[name] != 1:
                    raise AlgebraicLoopError(f"loops: iterate: participant '{name}' of the loop steps every "
                                             f"{self.decimation[name]} steps; iterated participants step every step")
            for c in self.connections:
                if f"{c.source} -> {c.target}" in torn:
                    lanes = (self.participants[c.source.participant].outputs[c.source.variable].type,
                             self.participants[c.target.participant].inputs[c.target.variable].type)
                    if lanes != ("Real", "Real"):
                        raise AlgebraicLoopError(f"loops: iterate tears {c.source} -> {c.target}, which is not "
                                                 f"Real to Real; name a Real connection in loops.break")

    def _transfers(self, immediate: bool) -> tuple[list[Transfer], list[ValueTransfer]]:
        """The Real-to-Real transfers (fast) and all others, of the immediate or snapshot kind."""
        index = {n: i for i, n in enumerate(self.names)}
        reals, values = [], []
        for c in self.connections:
            label = f"{c.source} -> {c.target}"
            if (label in self._immediate) != immediate:
                continue
            source = self.participants[c.source.participant].buffers
            target = self.participants[c.target.participant].buffers
            s_lane, s_index = source.output_slot(c.source.variable)
            t_lane, t_index = target.input_slot(c.target.variable)
            cast = getattr(c, "cast", None)
            if s_lane == t_lane == "real" and cast is None and not c.mapping:
                reals.append(Transfer(index[c.source.participant], s_index, index[c.target.participant], t_index,
                                      c.scale, c.offset))
            else:
                values.append(ValueTransfer(index[c.source.participant], s_lane, s_index,
                                            index[c.target.participant], t_lane, t_index,
                                            _mapped(c.mapping, CASTS[cast]) if c.mapping else CASTS[cast],
                                            c.scale, c.offset))
        return reals, values

    # -- run ------------------------------------------------------------------------------------

    def initialize(self, start_time: float, stop_time: float | None) -> None:
        """Set up every participant, propagate values in initialisation mode, then start."""
        plist = [self.participants[n] for n in self.names]
        self._plist = plist
        self._inputs = [p.buffers.inputs for p in plist]
        # What consumers and observers see. A participant with a step of n T_s (n > 1) computes
        # its outputs at t_k + n T_s in the step from t_k; they become visible only when that
        # time is reached (after macro step k + n - 1), as in libcosim. A sampled controller's
        # outputs hold from t_k on (zero-order hold) and are visible at once.
        self._input_values = [p.buffers.input_values for p in plist]
        self._outputs = []
        self._values = []
        self._pending = []
        for i, p in enumerate(plist):
            factor = self.decimation[self.names[i]]
            if factor > 1 and not getattr(p, "outputs_computed_in_step", False):
                published = (p.buffers.outputs.copy(), list(p.buffers.output_values))
                self._pending.append((i, (p.buffers.outputs, p.buffers.output_values), published, factor))
                self._outputs.append(published[0])
                self._values.append(published[1])
            else:
                self._outputs.append(p.buffers.outputs)
                self._values.append(p.buffers.output_values)
        self._snapshot = self._transfers(immediate=False)
        immediate = self._transfers(immediate=True)
        index = {n: i for i, n in enumerate(self.names)}
        self._after = {i: ([t for t in immediate[0] if t.source == i], [t for t in immediate[1] if t.source == i])
                       for i in range(len(plist))}
        self._after = {i: plan for i, plan in self._after.items() if plan[0] or plan[1]}
        self._steps = self._stepping_plan(index, immediate)
        self._checked = [not getattr(p, "outputs_always_finite", False) for p in plist]
        all_transfers = (self._snapshot[0] + immediate[0], self._snapshot[1] + immediate[1])
        # Outputs are checked finite (sources are finite by construction), so an input can become
        # NaN or inf only through a connection's scale or offset (an overflow): only the inputs of
        # such connections are checked, and the common step pays nothing for it.
        scaled = {t.target for t in (*all_transfers[0], *all_transfers[1]) if (t.scale, t.offset) != (1.0, 0.0)}
        self._inputs_checked = [i in scaled for i in range(len(plist))]
        for participant in (self.participants[n] for n in self.order):
            participant.setup(start_time, stop_time)
        flat = [(index[n], self.participants[n]) for n in self.order]
        for _ in range(max(1, len(plist))):
            for i, participant in flat:
                participant.set_inputs(self._inputs[i])
                participant.get_outputs()
                self._publish_all()
                self._apply(all_transfers)
        for _, participant in flat:
            participant.start()
        for i, participant in flat:
            participant.get_outputs()
            self._check_finite(i, start_time)
        self._publish_all()
        self._apply(all_transfers)

    def _stepping_plan(self, index: dict[str, int], immediate) -> list[tuple]:
        """``(index, participant, factor)`` per participant in order; a block of ``loops: iterate``
        is one entry ``(-1, _Block, 1)``."""
        plan = self.loop_plan
        if plan is None or not plan.blocks:
            return [(index[n], self.participants[n], self.decimation[n]) for n in self.order]
        connections = [c for c in self.connections if f"{c.source} -> {c.target}" in plan.immediate]
        units = stepping_units(self.order, plan.blocks, connections)
        torn_transfers = {f"{self.names[t.source]}.{self._output_name(t.source, t.source_index)} -> "
                          f"{self.names[t.target]}.{self._input_name(t.target, t.target_index)}": t
                          for t in self._snapshot[0]}
        steps = []
        for unit in units:
            if isinstance(unit, str):
                steps.append((index[unit], self.participants[unit], self.decimation[unit]))
                continue
            members, torn = plan.blocks[unit]
            members = [n for n in self.order if n in members]  # the order of the untorn connections
            block = _Block([(index[n], self.participants[n]) for n in members],
                           [(torn_transfers[label], label) for label in torn])
            steps.append((-1, block, 1))
        return steps

    def _output_name(self, i: int, slot: int) -> str:
        buffers = self._plist[i].buffers
        return next(n for n, s in zip(buffers.output_names, buffers.output_slots) if s == ("real", slot))

    def _input_name(self, i: int, slot: int) -> str:
        buffers = self._plist[i].buffers
        return next(n for n, s in zip(buffers.input_names, buffers.input_slots) if s == ("real", slot))

    def published(self, name: str) -> np.ndarray:
        """The Real output values of participant ``name`` as consumers and observers see them now."""
        return self._outputs[self.names.index(name)]

    def published_values(self, name: str) -> list:
        """The other output values (integers, booleans, strings, ...) of participant ``name``."""
        return self._values[self.names.index(name)]

    def _publish_all(self) -> None:
        for _, (real, values), published, _ in self._pending:
            published[0][:] = real
            published[1][:] = values

    def _apply(self, plan: tuple[Sequence[Transfer], Sequence[ValueTransfer]]) -> None:
        reals, others = plan
        inputs, outputs = self._inputs, self._outputs
        for t in reals:
            inputs[t.target][t.target_index] = t.scale * outputs[t.source][t.source_index] + t.offset
        if others:
            self._apply_values(others)

    def _apply_values(self, transfers: Sequence[ValueTransfer]) -> None:
        lanes_out = {"real": self._outputs, "value": self._values}
        lanes_in = {"real": self._inputs, "value": self._input_values}
        for t in transfers:
            value = lanes_out[t.source_lane][t.source][t.source_index]
            if t.cast is not None:
                value = t.cast(value)
            if t.target_lane == "real":
                value = t.scale * value + t.offset
            lanes_in[t.target_lane][t.target][t.target_index] = value

    def _check_finite(self, i: int, time: float, inputs: np.ndarray | None = None) -> None:
        # Fast path: the sum of finite floats is finite unless it overflows, which the exact
        # check below then clears. Costs well under a microsecond for a handful of values.
        participant = self._plist[i]
        buffers = participant.buffers
        values = inputs if inputs is not None else buffers.outputs
        if math.isfinite(sum(values.tolist())) or np.isfinite(values).all():
            return
        names = buffers.real_input_names if inputs is not None else buffers.real_output_names
        kind = "input" if inputs is not None else "output"
        for name, value in zip(names, values.tolist()):
            if math.isfinite(value):
                continue
            if self.nan_policy == "fail":
                error = NonFiniteInputError if inputs is not None else NonFiniteOutputError
                raise error(participant.name, name, float(value), time)
            if (participant.name, kind, name) not in self._warned:
                self._warned.add((participant.name, kind, name))
                log.warning("participant '%s': %s '%s' is %s at t = %g s", participant.name, kind, name, value, time)

    def _step_participant(self, i: int, participant: Participant, t: float, step: float) -> None:
        """One participant's step: inputs (checked where a scale could overflow them), doStep,
        outputs (checked finite), then the immediate transfers out of it."""
        if self._inputs_checked[i]:
            self._check_finite(i, t, self._inputs[i])  # a connection's scale can overflow to inf
        participant.set_inputs(self._inputs[i])
        try:
            participant.do_step(t, step)
        except TerminationRequested as request:
            self.termination = self.termination or request
        participant.get_outputs()
        if self._checked[i]:
            self._check_finite(i, t + step)
        after = self._after.get(i)
        if after is not None:
            self._apply(after)

    def _iterate(self, block: _Block, t: float, step: float) -> None:
        """``loops: iterate``: step the block's members from saved states until the torn values
        change by at most the tolerance (relative to max(1, |x|))."""
        members, torn = block.members, block.torn
        inputs, outputs = self._inputs, self._outputs
        tolerance, limit = self.loops.tolerance, self.loops.max_iterations
        states = [participant.save_state() for _, participant in members]
        worst, where = math.inf, ""
        try:
            for iteration in range(1, limit + 1):
                for i, participant in members:
                    self._step_participant(i, participant, t, step)
                worst = 0.0
                for transfer, label in torn:
                    new = transfer.scale * outputs[transfer.source][transfer.source_index] + transfer.offset
                    change = abs(new - inputs[transfer.target][transfer.target_index]) / max(1.0, abs(new))
                    if not change <= worst:
                        worst, where = change, label
                    inputs[transfer.target][transfer.target_index] = new
                if worst <= tolerance:
                    break
                for (_, participant), state in zip(members, states):
                    participant.restore_state(state)
            else:
                raise AlgebraicLoopError(
                    f"loops: iterate did not converge at t = {t:g} s within {limit} iterations: the value on "
                    f"{where} still changed by {worst:.3g} (relative; the tolerance is {tolerance:g}). Raise "
                    f"loops.max_iterations, or break the loop with 'loops: delay'")
        finally:
            for (_, participant), state in zip(members, states):
                participant.free_state(state)
        stats = self.loop_iterations
        stats["steps"] += 1
        stats["iterations"] += iteration
        stats["max"] = max(stats["max"], iteration)

    def do_step(self, step_index: int, t: float, t_next: float | None = None) -> None:
        """Macro step ``step_index``: from ``t = t_k`` to ``t_k + T_s``.

        The step size handed to a participant of step multiple ``n`` is ``t_k+n - t_k``, the
        difference of the two communication points of the exact (integer) time grid, so that
        ``t_k + h`` is exactly the next point (a constant ``n T_s`` can be an ulp off it), as fmpy
        passes it; without a clock (``clock``, set by :class:`Execution`) it is ``n T_s``.

        A participant that asks to end the simulation (:class:`TerminationRequested`) ends the run
        after this macro step: the others still take their step, then ``termination`` holds the
        request (the first one, if several ask) and :class:`Execution` stops.
        """
        self._apply(self._snapshot)
        h, clock, step_participant = self.base_step, self.clock, self._step_participant
        sizes: dict[int, float] = {1: t_next - t} if t_next is not None else {}
        for i, participant, factor in self._steps:
            if step_index % factor:
                continue
            step = sizes.get(factor)
            if step is None:
                step = sizes[factor] = clock(step_index + factor) - t if clock is not None else h * factor
            if i < 0:  # a block of participants in an algebraic loop (loops: iterate)
                self._iterate(participant, t, step)
            else:
                step_participant(i, participant, t, step)
        for _, (real, values), published, factor in self._pending:
            if (step_index + 1) % factor == 0:  # the time its last step computed is reached
                published[0][:] = real
                published[1][:] = values

    def terminate(self, failed: bool = False) -> None:
        """Terminate every participant (all of them, even if one fails); re-raise the first error.

        ``failed``: the run did not complete, so no participant's state can be trusted (an FMU
        instance is then freed, never kept for reuse).
        """
        first: Exception | None = None
        for participant in self.participants.values():
            try:
                if failed and hasattr(participant, "abandon"):
                    participant.abandon()
                participant.terminate()
            except Exception as exc:  # keep going: every FMU must be freed
                first = first or exc
        if first is not None:
            raise first
