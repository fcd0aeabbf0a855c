"""The kinds of YAML document cosim reads, and the command each belongs to.

Every document may say what it is with a top-level ``kind:``: ``run`` (a run file: ``cosim
run``), ``suite`` (a validation suite: ``cosim validate``) or ``comparison`` (a study:
``cosim compare``). Without it the kind follows from the shape, as the files had it before
``kind:`` existed: ``participants`` makes a run file, ``base`` + ``criteria`` (or ``matrix``) a
suite, ``runs`` + ``reference`` a comparison, ``name`` + ``variables`` a plant definition
(``fmus/<Name>/model.yaml``, whose own ``kind`` is the model's: ``continuous`` or ``discrete``).
A command given a document of another kind says which command reads it; ``cosim check`` reads a
document of no recognisable kind as a run file (whose reader names every key it misses).
"""

from __future__ import annotations

from typing import Any

from cosim.errors import ConfigError, Problem

KINDS = ("run", "suite", "comparison")

#: kind -> (what it is, the command that reads it)
DESCRIPTIONS = {
    "run": ("a run file", "cosim run {file} --out DIR"),
    "suite": ("a validation suite", "cosim validate {file} --out DIR"),
    "comparison": ("a comparison", "cosim compare {file} --out DIR"),
    "plant": ("a plant definition (fmus/<Name>/model.yaml)", "cosim build-fmus {name}"),
}


def kind_of(data: Any) -> str | None:
    """``run``, ``suite``, ``comparison``, ``plant`` or None (not a cosim document)."""
    if not isinstance(data, dict):
        return None
    declared = data.get("kind")
    if declared in KINDS:
        return declared
    if "variables" in data and "name" in data:
        return "plant"
    if "base" in data and ("criteria" in data or "matrix" in data):
        return "suite"
    if "runs" in data and "reference" in data:
        return "comparison"
    if "participants" in data or "time" in data:
        return "run"
    return None


def expect_kind(data: Any, file: str, expected: str) -> None:
    """ConfigError naming the right command when ``data`` is another kind of document than
    ``expected``; a ``kind:`` that is no kind at all is named too."""
    if not isinstance(data, dict):
        return  # the reader's own "expected a mapping"
    declared = data.get("kind")
    line = data.key_lines.get("kind") if hasattr(data, "key_lines") else None
    if "kind" in data and declared not in KINDS and kind_of(data) != "plant":
        raise ConfigError([Problem(file, line, "kind", f"unknown kind {declared!r}; expected one of "
                                                       f"{', '.join(KINDS)}")])
    found = kind_of(data)
    if found is None or found == expected:
        return
    what, command = DESCRIPTIONS[found]
    raise ConfigError([Problem(file, line, "kind" if "kind" in data else "",
                               f"this is {what}, not {DESCRIPTIONS[expected][0]}: use "
                               f"'{command.format(file=file, name=data.get('name', 'NAME'))}'" + ("" if found == "plant" else
                                                                   f" (or 'cosim check {file}')"))])
