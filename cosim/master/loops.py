"""Algebraic loops under Gauss-Seidel: found per variable, then refused, delayed or iterated.

Under Gauss-Seidel ordering a connection out of an output with *direct feedthrough* (an output
that depends, within the time instant, on an input that is driven) carries the value its source
has just computed, so the source must step first. Two questions follow, and they are different:

* **Is there an algebraic loop?** Only if a chain of such dependencies closes *per variable*:
  output ``A.y`` depends on input ``A.u`` (ModelStructure), a connection takes ``A.y`` to
  ``B.v``, ``B.w`` depends on ``B.v``, a connection takes ``B.w`` back to ``A.u``. The graph
  has a node per exposed input and output; its edges are the connections and each output's
  dependencies on the inputs (all inputs when unknown; every input for a sampled controller).
* **Can the participants be ordered?** A participant steps once per macro step, so a cycle of
  immediate connections between *participants* needs one connection that carries the previous
  value. When that cycle is not an algebraic loop (some connection on it ends in an input that
  the next output on the cycle does not depend on), delaying that connection changes nothing
  within the time instant: it is chosen so, and logged.

A true loop gets the run's policy (:class:`LoopPolicy`, ``loops:`` in a run file):

* ``error`` (default): refused before the run, with the cycle and the two alternatives;
* ``delay``: the loop is broken by carrying the previous value on the connection that lies on
  the most cycles (or on the connections the run names), with a warning naming them: what a
  Jacobi master does on every connection;
* ``iterate``: the participants of the loop step together as one block, and the block is
  repeated within the macro step from saved FMU states (get/set FMU state) with the torn
  connections' values updated, until they change by less than the tolerance (fixed-point
  iteration); more than ``max_iterations`` fails the run.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from cosim.errors import AlgebraicLoopError

POLICIES = ("error", "delay", "iterate")


@dataclass(frozen=True)
class LoopPolicy:
    """How Gauss-Seidel treats an algebraic loop; see the module docstring.

    ``break_at`` names connections (``"a.y -> b.u"``) to delay (``delay``) or to tear
    (``iterate``) instead of the chosen ones. ``tolerance`` is relative: a torn value ``x``
    has converged when it changes by at most ``tolerance * max(1, |x|)``.
    """

    policy: str = "error"
    break_at: tuple[str, ...] = ()
    tolerance: float = 1e-10
    max_iterations: int = 50


@dataclass
class OrderPlan:
    """What the loop analysis decided: the stepping order, which connections carry the value
    just computed (``immediate``), which the previous one (``delayed``, with the reason), and
    the blocks of participants iterated together (``blocks``: names in order, torn labels)."""

    order: list[str]
    immediate: set[str]
    delayed: dict[str, str] = field(default_factory=dict)  # label -> why
    blocks: list[tuple[list[str], list[str]]] = field(default_factory=list)


def label_of(connection) -> str:
    return f"{connection.source} -> {connection.target}"


def _depends(participant, output: str, inputs: Sequence[str]) -> set[str]:
    """The exposed inputs that ``output`` depends on within the time instant."""
    if getattr(participant, "outputs_computed_in_step", False):
        return set(inputs)  # a sampled controller: its output at t_k is computed from its inputs at t_k
    depends = participant.outputs[output].depends_on
    if depends is None:
        return set(inputs)  # unknown: all of them (FMI's rule)
    return set(depends) & set(inputs)


class _Graph:
    """The per-variable dependency graph of the exposed inputs and outputs."""

    def __init__(self, participants: Mapping[str, Any], connections: Sequence, exposed_inputs: Mapping[str, list]):
        self.participants = participants
        self.exposed = exposed_inputs
        self.by_target = {(c.target.participant, c.target.variable): c for c in connections}
        self.connections = list(connections)

    def output_depends(self, participant: str, output: str) -> set[str]:
        return _depends(self.participants[participant], output, self.exposed[participant])

    def feeds_through(self, connection) -> bool:
        """The connection carries the value just computed: its source output depends on some driven
        input of its participant, or the source is a sampled controller (whose output computed in
        the step from t_k holds from t_k on, so it steps first even without inputs)."""
        source = self.participants[connection.source.participant]
        if getattr(source, "outputs_computed_in_step", False):
            return True
        return bool(self.output_depends(connection.source.participant, connection.source.variable))

    def next_feeds(self, into, out_of) -> bool:
        """Does the input that ``into`` drives reach the output that ``out_of`` starts from?"""
        return (into.target.participant == out_of.source.participant
                and into.target.variable in self.output_depends(out_of.source.participant, out_of.source.variable))


def _cycles(nodes: Sequence[str], edges: Mapping[str, list[tuple[str, Any]]], limit: int = 2000) -> list[list[Any]]:
    """Simple cycles of a small directed multigraph as lists of edge payloads (at most ``limit``),
    each found once: from its smallest node (in ``nodes`` order) through larger ones only."""
    rank = {n: i for i, n in enumerate(nodes)}
    found: list[list[Any]] = []
    for start in nodes:
        stack = [(start, iter(edges.get(start, [])), [])]
        on_path = {start}
        while stack and len(found) < limit:
            node, children, path = stack[-1]
            for child, payload in children:
                if child == start:
                    found.append(path + [payload])
                elif child not in on_path and rank[child] > rank[start]:
                    on_path.add(child)
                    stack.append((child, iter(edges.get(child, [])), path + [payload]))
                    break
            else:
                stack.pop()
                on_path.discard(node)
    return found


def _is_algebraic(cycle: list, graph: _Graph) -> bool:
    """A participant cycle of immediate connections is an algebraic loop when each connection's
    target input feeds the next connection's source output."""
    return all(graph.next_feeds(cycle[i], cycle[(i + 1) % len(cycle)]) for i in range(len(cycle)))


def _edges(names: Sequence[str], connections: Sequence) -> dict[str, list[tuple[str, Any]]]:
    edges: dict[str, list[tuple[str, Any]]] = {n: [] for n in names}
    for c in connections:
        edges[c.source.participant].append((c.target.participant, c))
    return edges


def _topological(names: Sequence[str], connections: Sequence) -> list[str] | None:
    """Kahn's algorithm, stable (ties keep declaration order); None if there is a cycle."""
    indegree = {n: 0 for n in names}
    for c in connections:
        indegree[c.target.participant] += 1
    order, ready = [], [n for n in names if indegree[n] == 0]
    position = {n: i for i, n in enumerate(names)}
    while ready:
        node = ready.pop(0)
        order.append(node)
        for c in connections:
            if c.source.participant == node:
                indegree[c.target.participant] -= 1
                if indegree[c.target.participant] == 0:
                    ready.append(c.target.participant)
                    ready.sort(key=position.__getitem__)
    return order if len(order) == len(names) else None


def _choose_breaks(cycles: list[list], named: Sequence[str]) -> list:
    """Connections that break every cycle: the named ones first, then greedily the connection on
    the most remaining cycles (ties: the first declared)."""
    chosen, remaining = [], list(cycles)
    for c in (c for cycle in cycles for c in cycle if label_of(c) in named):
        if c not in chosen:
            chosen.append(c)
    remaining = [cycle for cycle in remaining if not any(c in chosen for c in cycle)]
    while remaining:
        counts: dict[int, tuple[int, Any]] = {}
        for cycle in remaining:
            for c in cycle:
                count, _ = counts.get(id(c), (0, c))
                counts[id(c)] = (count + 1, c)
        best = max(counts.values(), key=lambda item: item[0])[1]
        chosen.append(best)
        remaining = [cycle for cycle in remaining if best not in cycle]
    return chosen


def plan_order(names: Sequence[str], participants: Mapping[str, Any], connections: Sequence,
               exposed_inputs: Mapping[str, list], policy: LoopPolicy) -> OrderPlan:
    """The Gauss-Seidel order of ``names`` (see the module docstring); AlgebraicLoopError for a
    true loop under ``error``, or a named connection that is on no loop."""
    graph = _Graph(participants, connections, exposed_inputs)
    immediate = [c for c in connections if graph.feeds_through(c)]
    known = {label_of(c) for c in connections}
    unknown = [label for label in policy.break_at if label not in known]
    if unknown:
        raise AlgebraicLoopError(f"loops.break names no connection of the run: {', '.join(unknown)} "
                                 f"(write them as 'a.y -> b.u')")
    delayed: dict[str, str] = {}
    # 1. Participant cycles that are no algebraic loop: delay a connection whose target input
    #    does not feed the next output on the cycle (nothing changes within the instant).
    while True:
        cycles = _cycles(list(names), _edges(names, immediate))
        false = [cycle for cycle in cycles if not _is_algebraic(cycle, graph)]
        if not false:
            break
        cycle = false[0]
        harmless = next(cycle[i] for i in range(len(cycle)) if not graph.next_feeds(cycle[i], cycle[(i + 1) % len(cycle)]))
        delayed[label_of(harmless)] = "no algebraic loop: the input it drives does not feed the next output"
        immediate = [c for c in immediate if c is not harmless]
    # 2. True algebraic loops.
    loops = _cycles(list(names), _edges(names, immediate))
    blocks: list[tuple[list[str], list[str]]] = []
    if loops:
        if policy.policy == "error":
            cycle = loops[0]
            raise AlgebraicLoopError(
                "algebraic loop through direct feedthrough: " + ", then ".join(label_of(c) for c in cycle)
                + ". Every output on this cycle depends on an input within the same time instant (ModelStructure). "
                  "Set 'loops: delay' (carry the previous value on one connection of the loop), 'loops: iterate' "
                  "(fixed-point iteration within each step), or use algorithm: jacobi")
        breaks = _choose_breaks(loops, policy.break_at)
        why = "breaks the algebraic loop (loops: delay)" if policy.policy == "delay" else "torn (loops: iterate)"
        for c in breaks:
            delayed[label_of(c)] = why
        immediate = [c for c in immediate if c not in breaks]
        if policy.policy == "iterate":
            blocks = _blocks(names, loops, breaks)
    order = _topological(list(names), immediate)
    assert order is not None, "cycles remain after breaking them"  # noqa: S101 - an internal invariant
    return OrderPlan(order, {label_of(c) for c in immediate}, delayed, blocks)


def _blocks(names: Sequence[str], loops: list[list], breaks: list) -> list[tuple[list[str], list[str]]]:
    """Groups of participants that share a loop (connected through common cycles), with the torn
    connections of each."""
    groups: list[tuple[set[str], set[str]]] = []
    for cycle in loops:
        members = {c.source.participant for c in cycle} | {c.target.participant for c in cycle}
        torn = {label_of(c) for c in cycle if c in breaks}
        merged = [g for g in groups if g[0] & members]
        for g in merged:
            groups.remove(g)
            members |= g[0]
            torn |= g[1]
        groups.append((members, torn))
    position = {n: i for i, n in enumerate(names)}
    return [(sorted(members, key=position.__getitem__), sorted(torn)) for members, torn in groups]


def stepping_units(order: Sequence[str], blocks: list[tuple[list[str], list[str]]],
                   immediate: Sequence) -> list[str | int]:
    """The stepping order with each block as one unit (its index in ``blocks``), the members of
    a block contiguous: a topological order of the graph in which each block is one node."""
    block_of = {name: b for b, (members, _) in enumerate(blocks) for name in members}
    units: list[str | int] = []
    for name in order:
        unit = block_of.get(name, name)
        if unit not in units:
            units.append(unit)
    edges = {(block_of.get(c.source.participant, c.source.participant),
              block_of.get(c.target.participant, c.target.participant)) for c in immediate}
    edges = {(a, b) for a, b in edges if a != b}
    position = {u: i for i, u in enumerate(units)}
    indegree = {u: 0 for u in units}
    for _, b in edges:
        indegree[b] += 1
    ready, result = [u for u in units if indegree[u] == 0], []
    while ready:
        ready.sort(key=position.__getitem__)
        unit = ready.pop(0)
        result.append(unit)
        for a, b in edges:
            if a == unit:
                indegree[b] -= 1
                if indegree[b] == 0:
                    ready.append(b)
    assert len(result) == len(units), "a block is not a node of an acyclic graph"  # noqa: S101
    return result
