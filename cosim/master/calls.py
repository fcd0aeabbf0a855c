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

import os
import re
import types
import weakref
from collections.abc import Callable, Mapping

_MARK = " of participant "
_LABEL = re.compile(r"^(?P<call>.+) of participant '(?P<participant>.*)'$")


_python_calls: weakref.WeakSet[types.CodeType] = weakref.WeakSet()  # labelled calls of Python participants


def label_calls(participant: object, name: str, calls: Mapping[str, str], python: bool = False) -> None:
    """Rebind each method ``calls`` names on ``participant`` (an instance) to a copy whose code is
    named ``"<calls[method]> of participant '<name>'"``. ``python``: the participant is Python code
    (a controller), which the run guard may interrupt anywhere (:func:`in_python_participant`)."""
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
        if python:
            _python_calls.add(code)


def in_python_participant(frame: types.FrameType | None) -> bool:
    """True while the innermost labelled call on the stack of ``frame`` is a Python participant's
    (a controller's step): Python code of ours or the user's, never inside an FMU."""
    while frame is not None:
        if frame.f_code in _callback_codes:
            return False
        if call_of(frame.f_code.co_name) is not None:
            return frame.f_code in _python_calls
        frame = frame.f_back
    return False


def call_of(code_name: str) -> tuple[str, str] | None:
    """``(participant, call)`` for a labelled code name, else None."""
    if _MARK not in code_name:
        return None
    match = _LABEL.match(code_name)
    return (match["participant"], match["call"]) if match else None


# While the compiled stepping loop runs (it has no Python frames of its own), the function that
# says which participant and call it is in (:meth:`cosim.master.compiled.CompiledLoop.current_call`).
compiled_probe: Callable[[], tuple[str, str] | None] | None = None

# Python code that runs *inside* a participant's C call: the folders of FMUs whose binary embeds
# Python (a PythonFMU's slave, extracted with the FMU, and the pythonfmu package it imports), and
# the functions that FMUs call back (the FMI logger). An exception raised there would reach the
# FMU's C code, which turns it into fmi2Fatal or crashes; see :func:`in_foreign_code`.
_foreign_folders: set[str] = set()  # the extraction folders of FMUs loaded now
_foreign_packages: set[str] = set()  # packages only such FMUs import (pythonfmu)
_callback_codes: set[types.CodeType] = set()


def foreign_code_folder(folder, inside: bool = True) -> None:
    """Python files below ``folder`` run inside FMU calls (a PythonFMU's extraction folder), or,
    with ``inside=False``, no more (the FMU is freed, its folder removed)."""
    path = os.path.join(os.path.abspath(str(folder)), "")
    if inside:
        _foreign_folders.add(path)
    else:
        _foreign_folders.discard(path)


def foreign_package(folder) -> None:
    """Python files below ``folder`` (a package such as pythonfmu) run only inside FMU calls."""
    _foreign_packages.add(os.path.join(os.path.abspath(str(folder)), ""))


def embedded_python() -> bool:
    """True while an FMU whose calls run Python (a PythonFMU) is loaded in this process."""
    return bool(_foreign_folders)


def callback(function: Callable) -> Callable:
    """Mark ``function`` as called back from a participant's C code (decorator)."""
    _callback_codes.add(function.__code__)
    return function


def in_foreign_code(frame: types.FrameType | None) -> bool:
    """True while the thread of ``frame`` runs Python code that a participant's C code called: a
    callback of :func:`callback`, or a file below a :func:`foreign_code_folder`. The run guard
    raises no exception there (the FMU would catch it): it waits for the call to return."""
    folders = (*_foreign_folders, *_foreign_packages) if _foreign_folders else ()
    while frame is not None:
        code = frame.f_code
        if code in _callback_codes or (folders and code.co_filename.startswith(folders)):
            return True
        frame = frame.f_back
    return False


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
