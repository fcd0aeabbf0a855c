"""A participant that ends the process from inside a call: an FMU's ``exit()`` or ``_exit()``.

Some FMUs call ``exit()`` on an error instead of returning ``fmi2Error``; the process then ends
with the FMU's status (often 0) and nothing of cosim runs: no ``finally``, no Python ``atexit``.
The FMU participant redirects those calls of its binary to :func:`participant_exited`
(:mod:`cosim.participants.exit_hook`), which

1. hands a :class:`~cosim.errors.ParticipantExited` to the handler of the run in progress (the
   runner's: the rows recorded so far to disk, run.json ``status: "crashed"`` with the
   participant, the call and the step, one line on stderr), or, outside a run (``cosim check``
   initialising), prints one line;
2. ends the process with exit code :data:`EXIT_CODE`, whatever status the FMU gave: an exit from
   inside an FMU never looks like success.

Only one ending runs (:func:`end_process`, which the run guard's hard stop uses too): a second
thread that gets here waits for the first to end the process. The cleanups registered with
:func:`at_end` (temporary folders) run before ``os._exit``, which runs no ``atexit``.
"""

from __future__ import annotations

import contextlib
import os
import sys
import threading
from collections.abc import Callable, Iterator
from typing import NoReturn

from cosim.errors import ParticipantExited
from cosim.master.calls import call_in_progress

EXIT_CODE = 1

_handlers: list[Callable[[ParticipantExited], None]] = []
_cleanups: list[Callable[[], None]] = []  # run before os._exit (temporary folders)
ending = threading.Lock()  # held by whoever ends the process; never released


def at_end(cleanup: Callable[[], None]) -> None:
    """Run ``cleanup`` whenever :func:`end_process` ends the process (``os._exit`` runs no atexit)."""
    if cleanup not in _cleanups:
        _cleanups.append(cleanup)


def end_process(code: int, keep: Callable[[], None] | None = None, wait: float = 10.0) -> NoReturn:
    """End the process from wherever it is (a thread stuck beside a C call, an FMU's exit):
    ``keep()`` (what the run keeps: rows, run.json), the :func:`at_end` cleanups, ``os._exit``.
    One ending per process: a second caller waits for the first (which ends the process) at most
    ``wait`` seconds, then ends it itself; nothing here can keep the process alive."""
    try:
        if ending.acquire(timeout=wait) and keep is not None:
            keep()
    finally:
        try:
            for cleanup in _cleanups:
                try:
                    cleanup()
                except Exception:  # noqa: BLE001 - the process ends next; the others still run
                    pass
        finally:
            os._exit(code)


@contextlib.contextmanager
def handled_by(handler: Callable[[ParticipantExited], None]) -> Iterator[None]:
    """While the block runs, an exit inside a participant is handed to ``handler`` (which keeps
    what can be kept; the process ends after it returns or raises)."""
    _handlers.append(handler)
    try:
        yield
    finally:
        _handlers.remove(handler)


def participant_exited(exit_function: str, status: int, participant: str | None = None,
                       function: str | None = None) -> NoReturn:
    """End the process after an exit call inside a participant (never returns).

    ``participant`` and ``function`` name the call when the caller knows them; else they are taken
    from the labelled call in progress on the main thread (:mod:`cosim.master.calls`)."""
    def keep() -> None:
        nonlocal participant, function
        if function is None or participant is None:
            found = call_in_progress(sys._current_frames().get(threading.main_thread().ident))
            if found is not None:
                participant = participant or found[0]
                function = function or found[1]
        error = ParticipantExited(participant, function, exit_function, status)
        if _handlers:
            _handlers[-1](error)
        else:
            print(f"cosim: {error}: the process ends here", file=sys.stderr, flush=True)

    end_process(EXIT_CODE, keep)
