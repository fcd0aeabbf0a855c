"""The guard of a run in this process: timeouts, signals, and a hard stop when the run is stuck.

Python can interrupt Python code, but not a C function: while an FMU's ``doStep`` runs (a ctypes
call, which releases the GIL), a signal handler or an exception waits until the call returns, and
a call that never returns holds the run for ever. :class:`RunGuard` watches the run from a
second thread:

* **Timeouts.** ``run_timeout`` [s] for the whole run, ``call_timeout`` [s] for any one call into
  a participant: every ``poll`` seconds the thread looks at the main thread's stack for the
  labelled participant call in progress (:mod:`cosim.master.calls`) and the execution's step; if
  the same call has been in progress longer than ``call_timeout``, or the run longer than
  ``run_timeout``, it raises :class:`~cosim.errors.RunTimeout` in the main thread (an
  asynchronous exception, delivered as soon as that thread runs Python again).
* **Signals.** SIGTERM and SIGHUP raise :class:`~cosim.errors.RunInterrupted` as SIGINT raises
  KeyboardInterrupt; ``signal.set_wakeup_fd`` lets the thread see any of the three even while the
  main thread is inside a C call.
* **Hard stop.** If the main thread has not taken up the timeout or the signal after ``grace``
  seconds (it is stuck in C), the thread calls ``hard_stop(status, error)``: the runner's function
  that writes what was recorded and run.json from this thread and ends the process with
  ``os._exit`` (nothing else can end a thread that is stuck in C).

The main thread calls :meth:`RunGuard.acknowledge` as soon as it handles the exception, which
cancels the hard stop. Used as a context manager around the stepping of one run.
"""

from __future__ import annotations

import ctypes
import signal
import socket
import sys
import threading
import time
from collections.abc import Callable

from cosim.documents import scratch
from cosim.errors import RunInterrupted, RunTimeout
from cosim.master import exits, shield
from cosim.master.calls import (
    call_in_progress,
    embedded_python,
    in_foreign_code,
    in_python_participant,
)

exits.at_end(scratch.remove_all)  # os._exit runs no atexit: an SSP's, an FMU's folders go before it

_HANDLED_SIGNALS = tuple(getattr(signal, name) for name in ("SIGTERM", "SIGHUP") if hasattr(signal, name))


def _raise_in_thread(thread_id: int, exception: type[BaseException] | None) -> None:
    """Schedule ``exception`` (a class) in the thread, or clear a scheduled one (None)."""
    ctypes.pythonapi.PyThreadState_SetAsyncExc(ctypes.c_ulong(thread_id),
                                               ctypes.py_object(exception) if exception else None)


def _interrupted(signum: int, frame) -> None:
    """SIGTERM and SIGHUP: RunInterrupted, held inside a shielded section. While Python code runs
    inside an FMU call (a PythonFMU's slave, which would catch it), or a stepping loop runs (the
    rows the compiled loop recorded are taken up between its return and the next step), the run
    stops before its next step instead; a controller's Python code is interrupted at once."""
    name = signal.Signals(signum).name
    error = RunInterrupted(name, 128 + signum)
    if in_foreign_code(frame) or (shield.stepping[0] and not in_python_participant(frame)):
        shield.request_stop(error)
    elif not shield.hold(error):  # inside a shielded section it is raised when the section ends
        raise error


def _keyboard_interrupt(signum: int, frame) -> None:
    """SIGINT as Python's default handler (a KeyboardInterrupt: RunInterrupted is one), but held
    as :func:`_interrupted` holds the others."""
    _interrupted(signum, frame)


class InterruptOnSignals:
    """Context manager: SIGTERM and SIGHUP raise :class:`~cosim.errors.RunInterrupted` in the main
    thread (as SIGINT raises KeyboardInterrupt), so ``finally`` blocks run; restored on exit. Does
    nothing outside the main thread."""

    def __enter__(self) -> InterruptOnSignals:
        self._previous: dict[int, object] = {}
        if threading.current_thread() is threading.main_thread():
            for signum in _HANDLED_SIGNALS:
                self._previous[signum] = signal.signal(signum, _interrupted)
        return self

    def __exit__(self, *exc_info) -> None:
        for signum, handler in self._previous.items():
            signal.signal(signum, handler)


class RunGuard:
    """See the module docstring. ``progress()`` returns ``(step, time [s])`` of the execution."""

    def __init__(self, run_timeout: float | None, call_timeout: float | None,
                 progress: Callable[[], tuple[int, float]],
                 hard_stop: Callable[[str, BaseException], None] | None = None,
                 grace: float = 2.0, poll: float = 0.05, report: Callable[..., None] | None = None,
                 started: float | None = None, phase: str | None = None, stepping: bool = False):
        self.run_timeout = run_timeout
        self.call_timeout = call_timeout
        self.started = started  # time.monotonic() the run's timeout counts from (default: entering)
        self.phase = phase  # what the guarded block does, if not the stepping: said in a timeout
        self.stepping = stepping  # the block steps a run: a timeout may wait for the next step (shield)
        self.progress = progress
        self.hard_stop = hard_stop
        self.report = report  # called every poll with step, time, participant, call (cosim run --isolate)
        self.grace = grace
        self.poll = poll if call_timeout is None else min(poll, call_timeout / 10)
        if report is not None:
            self.poll = min(self.poll, 0.01)  # the record a crash report relies on: at most 10 ms old
        self.fired: BaseException | None = None  # the RunTimeout / RunInterrupted of this run
        self._undelivered: type[BaseException] | None = None  # fired inside an FMU call: raised once it returns
        self._acknowledged = threading.Event()
        self._stopped = threading.Event()
        self._lock = threading.Lock()
        self._main_id = threading.main_thread().ident
        self._target_id: int | None = None
        self._thread: threading.Thread | None = None
        self._wakeup: tuple[socket.socket, socket.socket] | None = None
        self._previous_fd = -1
        self._previous_handlers: dict[int, object] = {}

    # -- context -------------------------------------------------------------------------------

    def __enter__(self) -> RunGuard:
        self._target_id = threading.get_ident()
        self._started = self.started if self.started is not None else time.monotonic()
        if self._target_id == self._main_id:  # signals reach the main thread only
            self._install_signals()
        if self.run_timeout or self.call_timeout or self._wakeup is not None or self.report is not None:
            self._thread = threading.Thread(target=self._watch, name="cosim-run-guard", daemon=True)
            self._thread.start()
        return self

    def __exit__(self, exc_type, exc, traceback) -> None:
        with self._lock:
            self._stopped.set()
            if self.fired is not None and not self._acknowledged.is_set() and self._target_id is not None:
                _raise_in_thread(self._target_id, None)  # fired as the run ended: not delivered
        if self._thread is not None:
            self._thread.join()
        self._restore_signals()
        held = shield.take_stop()
        if exc is None and isinstance(held, KeyboardInterrupt):  # a signal no step took up: never lost
            raise held
        fired = self.fired
        if exc is not None and exc is not fired and (isinstance(exc, RunTimeout) and isinstance(fired, RunTimeout)
                                                     or isinstance(exc, KeyboardInterrupt)
                                                     and isinstance(fired, RunInterrupted)):
            raise fired.with_traceback(traceback) from None  # the bare class raised in the thread: say it all

    def acknowledge(self) -> None:
        """The run's thread handles the timeout or interrupt itself: no hard stop."""
        self._acknowledged.set()

    def set_limits(self, run_timeout: float | None, call_timeout: float | None) -> None:
        """Change the limits of a guard that runs (the run file's, once it is read)."""
        self.run_timeout, self.call_timeout = run_timeout, call_timeout
        if call_timeout is not None:
            self.poll = min(self.poll, call_timeout / 10)

    # -- signals -------------------------------------------------------------------------------

    def _install_signals(self) -> None:
        try:
            reader, writer = socket.socketpair()
            reader.setblocking(False)
            writer.setblocking(False)
            self._previous_fd = signal.set_wakeup_fd(writer.fileno(), warn_on_full_buffer=False)
        except (ValueError, OSError):  # not the main thread of the main interpreter
            return
        self._wakeup = (reader, writer)
        for signum in _HANDLED_SIGNALS:
            self._previous_handlers[signum] = signal.signal(signum, _interrupted)
        if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
            self._previous_handlers[signal.SIGINT] = signal.signal(signal.SIGINT, _keyboard_interrupt)

    def _restore_signals(self) -> None:
        for signum, handler in self._previous_handlers.items():
            signal.signal(signum, handler)
        self._previous_handlers.clear()
        if self._wakeup is not None:
            signal.set_wakeup_fd(self._previous_fd)
            for end in self._wakeup:
                end.close()
            self._wakeup = None

    def _received_signal(self) -> int | None:
        if self._wakeup is None:
            return None
        try:
            data = self._wakeup[0].recv(64)
        except (BlockingIOError, OSError):
            return None
        relevant = [s for s in data if s in (signal.SIGINT, *_HANDLED_SIGNALS)]
        return relevant[-1] if relevant else None

    # -- the watching thread -------------------------------------------------------------------

    def _in_progress(self) -> tuple[tuple[str, str] | None, str]:
        """The labelled call in progress, and how the run's thread may be interrupted now:
        ``"raise"`` (an asynchronous exception: it runs Python code of cosim's or a controller's),
        ``"step"`` (a stepping loop runs: before the next step, as it may be in, or about to
        enter, an FMU call, where an FMU that embeds Python would catch the exception) or
        ``"wait"`` (outside the stepping, in an FMU's Python or in a call of a process that has
        loaded such an FMU: raised once the call has returned). An exception raised while a C
        FMU runs waits for the call's return by itself."""
        frame = sys._current_frames().get(self._target_id)
        found = call_in_progress(frame)
        if in_python_participant(frame):
            how = "raise"
        elif self.stepping and shield.stepping[0]:
            how = "step"
        elif in_foreign_code(frame) or (found is not None and embedded_python()):
            how = "wait"  # in an FMU's Python, or in a call that may enter it: once the call has returned
        else:
            how = "raise"
        return found, how

    def _deliver(self, how: str) -> None:
        """Raise the timeout that waited for an FMU call to return, once it has (or, once a
        stepping loop runs, before its next step)."""
        if self._undelivered is None or how == "wait":
            return
        pending, self._undelivered = self._undelivered, None
        with self._lock:
            if self._stopped.is_set():
                return
            if how == "step":
                shield.request_stop(self.fired)
            else:
                _raise_in_thread(self._target_id, pending)

    def _watch(self) -> None:
        deadline_at: float | None = None  # when the fired exception must have been taken up
        call_key, call_since = None, time.monotonic()
        while not self._stopped.wait(self.poll):
            now = time.monotonic()
            signum = self._received_signal()
            in_progress, how = self._in_progress()
            self._deliver(how)
            step, t = self.progress()
            if self.report is not None:
                participant, call = in_progress or (None, None)
                self.report(step=step, time=t, participant=participant, call=call)
            if signum is not None and self.fired is None:
                name = signal.Signals(signum).name
                self.fired = RunInterrupted(name, 128 + signum, *(in_progress or (None, None)), t)
                deadline_at = now + self.grace  # the Python handler raises it if the thread runs Python
                if self.stepping and shield.stepping[0]:
                    shield.request_stop(self.fired)  # the compiled loop runs no Python handler: stop at its next step
            key = (in_progress, step)
            if key != call_key:
                call_key, call_since = key, now
            if self.fired is None and not shield.active():  # never cut a chunk of results in half
                if self.run_timeout and now - self._started > self.run_timeout:
                    self._fire(RunTimeout("run", self.run_timeout, *(in_progress or (None, None)), t, self.phase),
                               how)
                    deadline_at = now + self.grace
                elif self.call_timeout and in_progress is not None and now - call_since > self.call_timeout:
                    self._fire(RunTimeout("call", self.call_timeout, in_progress[0], in_progress[1], t, self.phase),
                               how)
                    deadline_at = now + self.grace
            if deadline_at is not None and now >= deadline_at and not self._acknowledged.is_set():
                self._hard_stop()
                return

    def _fire(self, error: RunTimeout, how: str = "raise") -> None:
        """Raise the timeout in the run's thread as :meth:`_in_progress` says it may be; the
        hard stop follows after the grace if the thread does not take it up."""
        with self._lock:
            if self._stopped.is_set():
                return
            self.fired = error
            if how == "step":
                shield.request_stop(error)
            elif how == "wait":
                self._undelivered = RunTimeout
            else:
                _raise_in_thread(self._target_id, RunTimeout)

    def _hard_stop(self) -> None:
        """End the process (one ending: an FMU's exit() may be ending it already), keeping what
        the run recorded; the temporary folders go with it (:func:`cosim.master.exits.at_end`)."""
        error = self.fired
        status = "timeout" if isinstance(error, RunTimeout) else "interrupted"
        code = error.exit_code if isinstance(error, RunInterrupted) else 1
        keep = (lambda: self.hard_stop(status, error)) if self.hard_stop is not None else None
        exits.end_process(code, keep)


def preparation_guard(run_timeout: float | None = None, call_timeout: float | None = None,
                      started: float | None = None, phase: str = "preparing the run",
                      discard: Callable[[], None] | None = None) -> RunGuard:
    """A guard for the work around a run, not its stepping: reading the run file and the FMUs'
    model descriptions, building the participants, ``cosim check``'s initialisation. A timeout
    is raised as :class:`~cosim.errors.RunTimeout` naming ``phase``; stuck in C past the grace,
    the guard calls ``discard`` (extraction folders), says so and ends the process (exit 1)."""
    def hard_stop(status: str, error: BaseException) -> None:
        if discard is not None:
            try:
                discard()
            except Exception:  # noqa: BLE001 - the process ends next
                pass
        print(f"cosim: {error}: the call did not return, so the process ends here", file=sys.stderr, flush=True)

    return RunGuard(run_timeout, call_timeout, lambda: (0, None), hard_stop, started=started, phase=phase)
