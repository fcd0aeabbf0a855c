"""What a long build says while it goes (issue 25 item 13): cross-compiling every plant for five
platforms with zig takes minutes, and a command that says nothing for minutes looks hung.

The builder calls :func:`report` with one line of text as each FMU of a cross build (zig, or
several platforms) and each platform's compile starts and finishes; a native build, about a
second an FMU, says nothing until ``cosim build-fmus`` lists what it built. Nothing is printed here: the command installs a callback with
:func:`reporting` (``cosim``'s CLI prints the lines on stderr through
:class:`cosim.runtime.progress.PreparationLines`), so this part needs no terminal code, and
without a callback (the Python API, tests) a build is as quiet as before.
"""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Callable, Iterator

_callback: Callable[[str], None] | None = None
_lock = threading.Lock()  # builds run in threads (build_all's jobs): one line at a time


@contextlib.contextmanager
def reporting(callback: Callable[[str], None] | None) -> Iterator[None]:
    """Send the build's lines to ``callback`` inside the block (None: keep them quiet)."""
    global _callback
    previous, _callback = _callback, callback
    try:
        yield
    finally:
        _callback = previous


def report(text: str) -> None:
    """One line about the build in progress (``VehicleLongitudinal.fmu: compiling for aarch64-linux``)."""
    callback = _callback
    if callback is not None:
        with _lock:
            callback(text)
