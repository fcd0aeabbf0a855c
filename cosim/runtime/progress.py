"""Progress that fits where it is shown: a bar on a terminal, plain lines in a CI log.

On a terminal (the stream is a TTY) a tqdm bar appears once the work takes longer than a second
(a run's bar is erased when the run ends, a suite's stays). Anywhere else (a CI job, a pipe, a file) nothing is redrawn: no
``\\r``, no escape codes; a long run prints one plain line every ``interval`` seconds (default 10,
``COSIM_PROGRESS_INTERVAL``), and a suite prints one line per finished run. A run that ends
before the first interval prints nothing. ``--quiet`` turns every form off.
"""

from __future__ import annotations

import os
import sys
import threading
import time
from typing import TextIO

DEFAULT_INTERVAL = 10.0  # [s] between two plain progress lines


def interval() -> float:
    try:
        value = float(os.environ.get("COSIM_PROGRESS_INTERVAL", DEFAULT_INTERVAL))
    except ValueError:
        return DEFAULT_INTERVAL
    return value if value > 0 else DEFAULT_INTERVAL


def on_terminal(stream: TextIO) -> bool:
    try:
        return stream.isatty()
    except (AttributeError, ValueError):  # a closed or a stream-like object without a terminal
        return False


def _seconds(value: float) -> str:
    return f"{value:.1f} s" if value < 10 else f"{value:.0f} s"


class Progress:
    """``total`` units of work labelled ``label``; :meth:`update` with the units done so far."""

    def __init__(self, total: int, label: str, unit: str = "step", enabled: bool = True,
                 stream: TextIO | None = None, leave: bool = False):
        self.total, self.label, self.unit = total, label, unit
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled and total > 0
        self._bar = None
        self._done = 0
        self._started = time.perf_counter()
        self._next_line = self._started + interval()
        if self.enabled and on_terminal(self.stream):
            from tqdm import tqdm

            self._bar = tqdm(total=total, desc=label, unit=unit, delay=1.0, leave=leave, mininterval=0.25,
                             file=self.stream)

    @property
    def terminal(self) -> bool:
        return self._bar is not None

    def update(self, done: int) -> None:
        """The units done so far (not an increment)."""
        if not self.enabled:
            return
        self._done = done
        if self._bar is not None:
            self._bar.update(done - self._bar.n)
            return
        now = time.perf_counter()
        if now >= self._next_line:
            self._next_line = now + interval()
            self._line(self._status(now))

    def finished(self, item: str, outcome: str) -> None:
        """One unit finished (a suite's run): a line in a log, a step of the bar on a terminal."""
        if not self.enabled:
            return
        self._done += 1
        if self._bar is not None:
            self._bar.update(1)
            return
        self._line(f"[{self._done}/{self.total}] {item}: {outcome}")

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def _status(self, now: float) -> str:
        elapsed = now - self._started
        share = self._done / self.total if self.total else 0.0
        left = f", about {_seconds(elapsed * (1 - share) / share)} left" if share > 0 else ""
        return f"{self._done}/{self.total} {self.unit}s ({100 * share:.0f} %), {_seconds(elapsed)}{left}"

    def _line(self, text: str) -> None:
        print(f"{self.label}: {text}", file=self.stream, flush=True)


class PreparationLines:
    """The lines of a long preparation (FMU builds: :mod:`cosim.fmubuild.reporting`) on
    ``stream``, as plain lines on a terminal and in a log alike: each message as ``label:
    message`` when it is said, and while nothing new is said for :func:`interval` seconds (one
    zig compile can take minutes), ``label: still working on <the last message> (N s)``.
    A context manager: the reminder thread starts with the first message (a command that builds
    nothing starts no thread) and stops when the block ends; ``enabled=False`` prints nothing."""

    def __init__(self, label: str, enabled: bool = True, stream: TextIO | None = None):
        self.label, self.enabled = label, enabled
        self.stream = stream if stream is not None else sys.stderr
        self._last, self._said = "", time.perf_counter()  # the last message and when it was said
        self._reminded = self._said  # when the last line (a message or a reminder) was printed
        self._done = threading.Event()
        self._thread: threading.Thread | None = None

    def __call__(self, message: str) -> None:
        if not self.enabled:
            return
        self._last, self._said = message, time.perf_counter()
        self._reminded = self._said
        self._print(message)
        if self._thread is None and not self._done.is_set():
            self._thread = threading.Thread(target=self._remind, name="cosim-preparation-lines", daemon=True)
            try:
                self._thread.start()
            except RuntimeError:  # no thread to be had (a memory limit): the lines without reminders
                pass

    def __enter__(self) -> PreparationLines:
        return self

    def __exit__(self, *exc_info) -> None:
        self._done.set()

    def _remind(self) -> None:
        while not self._done.wait(min(1.0, interval())):
            now = time.perf_counter()
            if self._last and now - self._reminded >= interval():
                self._reminded = now
                self._print(f"still working on {self._last} ({_seconds(now - self._said)})")

    def _print(self, text: str) -> None:
        try:
            print(f"{self.label}: {text}", file=self.stream, flush=True)
        except (OSError, ValueError):  # a closed stderr: the build goes on
            pass
