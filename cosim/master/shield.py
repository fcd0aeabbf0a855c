"""Sections an interrupt must not cut in half, such as one chunk of results reaching every sink.

A signal handler or a timeout raises its exception wherever the main thread happens to be; inside
:func:`shielded` it is held instead and raised when the outermost section ends, so that a chunk
is either in every results file (CSV and Parquet) or in none. Sections are short (one chunk
written); the run guard's hard stop still ends a process whose section never ends.

The run guard (:mod:`cosim.runtime.guard`) calls :func:`hold` from its signal handlers and does not
fire a timeout while :func:`active` is true; code that is not under a guard is unaffected.
"""

from __future__ import annotations

import ctypes
import os
import threading

_main = [threading.main_thread().ident]  # the thread signals reach (again after a fork)
os.register_at_fork(after_in_child=lambda: _main.__setitem__(0, threading.main_thread().ident))
_depth = 0
_held: list[BaseException] = []


class _Section:
    """The context manager :func:`shielded` returns (a class, not a generator: it is entered
    once per macro step, so it must cost well under a microsecond)."""

    __slots__ = ()

    def __enter__(self) -> None:
        global _depth
        if threading.get_ident() == _main[0]:  # signals reach the main thread only
            _depth += 1

    def __exit__(self, *exc_info) -> None:
        global _depth
        if threading.get_ident() != _main[0]:
            return
        _depth -= 1
        if _depth == 0 and _held:
            first = _held[0]
            _held.clear()
            if exc_info[1] is None:
                raise first


_SECTION = _Section()


def shielded() -> _Section:
    """Hold interrupts raised through :func:`hold` until the block ends (main thread only); an
    exception raised inside the block goes on, and the held interrupt is dropped with it."""
    return _SECTION


def hold(error: BaseException) -> bool:
    """Keep ``error`` for the end of the current section; False when no section is open."""
    if _depth == 0 or threading.get_ident() != _main[0]:
        return False
    _held.append(error)
    return True


def active() -> bool:
    """True while the main thread is inside a shielded section."""
    return _depth > 0


# -- a stop at the next step --------------------------------------------------------------------
#
# Where raising an exception into the run's thread is unsafe (it runs, or is about to run, Python
# code inside an FMU call: a PythonFMU's slave would catch it and return fmi2Fatal, or crash), the
# run guard asks for a stop instead: the stepping loops look at the request before every macro
# step, the Python loop here, the compiled loop through :data:`STOP_FLAG` (a C int it reads).
# :data:`stepping` says whether a stepping loop runs (only then does a request reach a step).

STOP_FLAG = ctypes.c_int32(0)
requested: list[BaseException] = []  # the stop asked for (one at most); read inline by the loops
stepping = [False]  # a stepping loop runs in the main thread


class _Stepping:
    """While the block runs, a stepping loop looks at :data:`requested` before every step."""

    __slots__ = ()

    def __enter__(self) -> None:
        stepping[0] = True

    def __exit__(self, *exc_info) -> None:
        stepping[0] = False


STEPPING = _Stepping()


def request_stop(error: BaseException) -> None:
    """Raise ``error`` in the run's thread before its next macro step."""
    if not requested:
        requested.append(error)
    STOP_FLAG.value = 1


def raise_if_stop_requested() -> None:
    """Raise the requested stop, if any (called by the stepping loops between steps). The flag is
    cleared first: a request made meanwhile keeps its flag, so the compiled loop stops again."""
    STOP_FLAG.value = 0
    if requested:
        raise requested.pop()


def take_stop() -> BaseException | None:
    """The requested stop that no step took up (the block ended first), cleared."""
    STOP_FLAG.value = 0
    return requested.pop() if requested else None
