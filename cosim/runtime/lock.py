"""One writer per results folder: an advisory lock on ``DIR/.cosim.lock``.

Two ``cosim run`` (or ``validate``, ``compare``) into one folder would interleave their files:
results.csv of one run beside run.json of the other, both exit 0. The lock is taken before
anything in the folder is touched; the second process fails at once with
:class:`~cosim.errors.OutputBusyError` naming the first (its pid, command and start time, which
the lock file holds). The lock is ``flock`` on the open file, so the kernel releases it when the
holder ends in any way (exit, crash, kill -9): a stale lock file never blocks a later run.
Platforms without ``fcntl`` (Windows) run unlocked.
"""

from __future__ import annotations

import datetime
import json
import os
import sys
from pathlib import Path

from cosim.documents.outputs import open_descriptor, output_folder
from cosim.errors import OutputBusyError

try:
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None

LOCK_NAME = ".cosim.lock"


class OutputLock:
    """Context manager holding the lock of results folder ``folder`` (created if missing)."""

    def __init__(self, folder: Path | str, what: str = "run"):
        self.folder = Path(folder)
        self.what = what
        self._fd: int | None = None

    def acquire(self) -> OutputLock:
        """Take the lock; OutputBusyError if another process holds it, ResultsWriteError if the
        folder cannot be made or written (a file of that name, a read-only place), LinkedOutputError
        if the lock file is a symbolic link (never followed: its target stays as it is)."""
        output_folder(self.folder)  # it may be a link: the user chose it; a link in it is refused
        if fcntl is None:
            return self
        fd = open_descriptor(self.folder / LOCK_NAME, read=True, truncate=False)  # a link there: refused
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            holder = _holder(fd)
            os.close(fd)
            raise OutputBusyError(f"results folder {self.folder} is in use by another cosim process ({holder}); "
                                  f"wait for it or give another --out") from None
        os.ftruncate(fd, 0)
        record = {"pid": os.getpid(), "command": " ".join(sys.argv), "what": self.what,
                  "started_at": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")}
        os.write(fd, (json.dumps(record) + "\n").encode())
        self._fd = fd
        return self

    def release(self) -> None:
        if self._fd is not None:
            try:
                os.ftruncate(self._fd, 0)
            except OSError:
                pass
            os.close(self._fd)  # closing the file releases the flock
            self._fd = None

    def __enter__(self) -> OutputLock:
        return self.acquire()

    def __exit__(self, *exc_info) -> None:
        self.release()


def _holder(fd: int) -> str:
    try:
        record = json.loads(os.pread(fd, 4096, 0).decode() or "{}")
    except (OSError, ValueError):
        record = {}
    if not record:
        return "its details are not written yet"
    return f"pid {record.get('pid')}, {record.get('what', 'run')} started {record.get('started_at')}: " \
           f"{record.get('command', '')}"
