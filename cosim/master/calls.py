"""Calls into participants that name themselves: which participant and which FMI function is running.

When an FMU hangs, crashes the process or is interrupted, the one thing a user needs is *which*
participant and *which* call. The participant's methods are rebound per instance to copies of
their functions whose code object is named ``"<call> of participant '<name>'"`` (for example
``fmi2DoStep of participant 'plant'``). That costs nothing per call (an instance attribute instead
of a class attribute), and the name appears wherever Python shows a frame:

* ``faulthandler``'s dump on a segfault or abort, which runs no Python code and can print only
  code names (``File ".../fmu.py", line 437 in fmi2DoStep of participant 'plant'``);
* :func:`call_in_progress`, which the watchdog (:mod:`cosim.runtime.watchdog`) applies to the main
  thread's frames to say what a run that timed out was doing;
* ordinary tracebacks.
"""

from __future__ import annotations

import re
import types
from collections.abc import Callable, Mapping

_MARK = " of participant "
_LABEL = re.compile(r"^(?P<call>.+) of participant '(?P<participant>.*)'$")


def label_calls(participant: object, name: str, calls: Mapping[str, str]) -> None:
    """Rebind each method ``calls`` names on ``participant`` (an instance) to a copy whose code is
    named ``"<calls[method]> of participant '<name>'"``."""
    for method, call in calls.items():
        function = getattr(type(participant), method, None)
        if not isinstance(function, types.FunctionType):
            continue
        code = function.__code__.replace(co_name=f"{call}{_MARK}'{name}'")
        renamed = types.FunctionType(code, function.__globals__, code.co_name, function.__defaults__,
                                     function.__closure__)
        renamed.__kwdefaults__ = function.__kwdefaults__
        renamed.__doc__ = function.__doc__
        renamed.__qualname__ = function.__qualname__
        setattr(participant, method, types.MethodType(renamed, participant))


def call_of(code_name: str) -> tuple[str, str] | None:
    """``(participant, call)`` for a labelled code name, else None."""
    if _MARK not in code_name:
        return None
    match = _LABEL.match(code_name)
    return (match["participant"], match["call"]) if match else None


# While the compiled stepping loop runs (it has no Python frames of its own), the function that
# says which participant and call it is in (:meth:`cosim.master.compiled.CompiledLoop.current_call`).
compiled_probe: Callable[[], tuple[str, str] | None] | None = None


def call_in_progress(frame: types.FrameType | None) -> tuple[str, str] | None:
    """The innermost labelled call on the stack of ``frame``: ``(participant, call)``, or None;
    in the compiled stepping loop, the call it is making."""
    probe = compiled_probe
    if probe is not None:
        found = probe()
        if found is not None:
            return found
    while frame is not None:
        found = call_of(frame.f_code.co_name)
        if found is not None:
            return found
        frame = frame.f_back
    return None
