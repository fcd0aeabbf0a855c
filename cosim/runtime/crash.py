"""How a run's process ended before the run did: the ``crash`` record of run.json and its line.

Two places report such an end: the parent of ``cosim run --isolate`` after its child died (a
signal, an exit code), and the run's own process when an FMU calls ``exit()`` inside a call
(:mod:`cosim.master.exits`). Both say the same things the same way: how it ended, the
participant and FMI call, and where in the run (the step in progress, or after the last one).
"""

from __future__ import annotations

from typing import Any


def position(done: int | None, total: int | None, time: float | None, phase: str | None = None
             ) -> tuple[str, float | None]:
    """Where in the run ``done`` completed steps of ``total`` stand, as a phrase, and the
    communication point [s] of the step in progress (``time``; None before the first step and
    after the last one): ``" in step 751 of 2000 (from t = 7.5 s)"``, ``" after the last step
    (2000 of 2000)"``, ``" before its first step, ..."`` (``phase``: ``"initialize"``,
    ``"terminate"`` or None)."""
    if done is None or phase == "initialize":
        return " before its first step, while the participants were instantiated and initialised", None
    if phase == "terminate" or (total is not None and done >= total):
        return f" after the last step ({done} of {total if total is not None else '?'})", None
    return (f" in step {done + 1} of {total if total is not None else '?'}"
            + (f" (from t = {time:g} s)" if time is not None else "")), time


def in_participant(participant: str | None, call: str | None) -> str:
    """``" in participant 'f', fmi2DoStep"``, or ``""`` when unknown."""
    if not participant:
        return ""
    return f" in participant '{participant}'" + (f", {call}" if call else "")


def crash_record(participant: str | None, call: str | None, done: int | None, time: float | None,
                 **how: Any) -> dict[str, Any]:
    """run.json's ``crash``: how it ended (``signal``, ``exit_code``, ``exit_function``, ...), the
    participant and FMI ``function``, the steps completed and the time of the step in progress."""
    return {**how, "participant": participant, "function": call, "steps_completed": done, "time": time}
