"""Roles: the interface a participant must offer to play a part in a run.

A run file may say ``role: longitudinal_plant`` on a participant (or list ``requires:`` inputs
and outputs inline). Before the run, the participant is checked against the role: every required
input and output must exist, with the role's unit where the participant declares one. This is
what makes a plant swappable by one line: a higher-fidelity FMU that offers the same interface
passes; one that lacks a variable fails with the list of what is missing.
"""

from __future__ import annotations

from dataclasses import dataclass

from cosim.master.connections import normalise_unit


@dataclass(frozen=True)
class Role:
    """Required inputs and outputs, name -> SI unit (``""`` = any unit)."""

    name: str
    inputs: dict[str, str]
    outputs: dict[str, str]
    description: str = ""


ROLES: dict[str, Role] = {
    role.name: role for role in (
        Role("longitudinal_plant", {"u": "m/s2", "theta": "rad", "s": "1"},
             {"v": "m/s", "x": "m", "a": "m/s2"},
             "point-mass longitudinal vehicle: commanded acceleration, grade and slip in; speed, position, acceleration out"),
        Role("lateral_plant", {"delta": "rad"},
             {"y": "m", "ydot": "m/s", "psi": "rad", "psidot": "rad/s", "X": "m", "Y": "m"},
             "lateral vehicle dynamics: road-wheel angle in; lateral position, heading and global position out"),
        Role("steering_actuator", {"delta_cmd": "rad"}, {"delta": "rad"},
             "steering actuator: commanded angle in, actual road-wheel angle out"),
    )
}


def interface_problems(role: Role, inputs: dict, outputs: dict) -> list[str]:
    """What a participant with ``inputs``/``outputs`` (name -> Variable) lacks for ``role``."""
    missing_in = [n for n in role.inputs if n not in inputs]
    missing_out = [n for n in role.outputs if n not in outputs]
    problems = []
    if missing_in or missing_out:
        parts = []
        if missing_in:
            parts.append("inputs " + ", ".join(missing_in))
        if missing_out:
            parts.append("outputs " + ", ".join(missing_out))
        problems.append(f"lacks what role '{role.name}' requires: " + "; ".join(parts))
    for kind, required, offered in (("input", role.inputs, inputs), ("output", role.outputs, outputs)):
        for name, unit in required.items():
            if name in offered and unit and offered[name].unit and \
                    normalise_unit(offered[name].unit) != normalise_unit(unit):
                problems.append(f"{kind} '{name}' has unit [{offered[name].unit}] but role "
                                f"'{role.name}' requires [{unit}]")
    return problems
