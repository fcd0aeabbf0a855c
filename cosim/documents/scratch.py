"""Temporary folders cosim makes (an FMU unpacked, an SSP unpacked, an export's staging, a
build, the suite's mailbox), and their removal however the command ends.

Every such folder is made by :func:`temporary_folder` (or the context manager :func:`temporary`)
in the temporary directory (``TMPDIR``), registered, and removed:

* when its user is done with it (:func:`remove`, the end of :func:`temporary`);
* when the process ends normally, by an exception, Ctrl-C or SIGTERM / SIGHUP (the ``cosim``
  command turns both into an interrupt): :func:`remove_all`, registered with ``atexit``;
* before the run guard's hard stop ends the process with ``os._exit`` (which runs no
  ``atexit``): the guard calls :func:`remove_all` itself.

A process killed with SIGKILL (or one that crashes in C) removes nothing. Each folder therefore
holds a marker, ``.cosim-owner`` (host name, pid and start time of its maker, the folder's own
path); the first folder a later process makes sweeps the temporary directory once
(:func:`sweep_stale`) and removes the ``cosim-*`` folders of its user whose maker ran on this host
and no longer exists (its pid gone, or taken by a process that started later). A folder of a live
process, of another user or of another host is never touched, nor a copy or a moved folder (the
path in its marker is not its own).
"""

from __future__ import annotations

import atexit
import contextlib
import json
import os
import shutil
import socket
import tempfile
import threading
from collections.abc import Iterator
from pathlib import Path

OWNER_FILE = ".cosim-owner"
PREFIX = "cosim-"

_made: dict[Path, int] = {}  # folder -> pid of its maker (a forked child must not remove its parent's)
_lock = threading.Lock()
_swept = False


def temporary_folder(prefix: str) -> Path:
    """A new folder ``TMPDIR/<prefix>XXXXXXXX`` (``prefix`` starts with ``cosim-``), removed by
    :func:`remove` or at the latest when the process ends (module docstring)."""
    global _swept
    if not _swept:
        _swept = True
        sweep_stale()
    folder = Path(tempfile.mkdtemp(prefix=prefix))
    with _lock:
        _made[folder] = os.getpid()
    owner = {"host": socket.gethostname(), "pid": os.getpid(), "started": _start_time(os.getpid()),
             "folder": str(folder)}
    (folder / OWNER_FILE).write_text(json.dumps(owner))
    return folder


def remove(folder: Path | str | None) -> None:
    """Remove a folder made by :func:`temporary_folder` (nothing if it is gone already)."""
    if folder is None:
        return
    folder = Path(folder)
    with _lock:
        _made.pop(folder, None)
    shutil.rmtree(folder, ignore_errors=True)


@contextlib.contextmanager
def temporary(prefix: str) -> Iterator[Path]:
    """:func:`temporary_folder` as a context manager: the folder is removed when the block ends."""
    folder = temporary_folder(prefix)
    try:
        yield folder
    finally:
        remove(folder)


def remove_all() -> None:
    """Remove every folder this process made and still holds (at exit, before a hard stop)."""
    with _lock:
        folders = [folder for folder, pid in _made.items() if pid == os.getpid()]
        _made.clear()
    for folder in folders:
        shutil.rmtree(folder, ignore_errors=True)


atexit.register(remove_all)


def sweep_stale() -> list[Path]:
    """Remove the ``cosim-*`` folders in the temporary directory whose maker (their
    ``.cosim-owner``) ran on this host as this user and is dead; returns them."""
    removed = []
    host, uid = socket.gethostname(), os.getuid() if hasattr(os, "getuid") else None
    try:
        entries = list(os.scandir(tempfile.gettempdir()))
    except OSError:
        return removed
    for entry in entries:
        if not entry.name.startswith(PREFIX) or not entry.is_dir(follow_symlinks=False):
            continue
        try:
            if uid is not None and entry.stat(follow_symlinks=False).st_uid != uid:
                continue
            owner = json.loads((Path(entry.path) / OWNER_FILE).read_text())
        except (OSError, ValueError):
            continue  # no marker: not a folder this scheme made, left alone
        if (isinstance(owner, dict) and owner.get("host") == host and owner.get("folder") == entry.path
                and _dead(owner.get("pid"), owner.get("started"))):
            shutil.rmtree(entry.path, ignore_errors=True)
            removed.append(Path(entry.path))
    return removed


def _dead(pid, started) -> bool:
    """The maker ``pid`` (which started at ``started``, its start time in clock ticks) is gone: no
    such process, a zombie, or another process that has its pid now."""
    if not isinstance(pid, int) or pid <= 0 or pid == os.getpid():
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    except OSError:  # exists (another user's), or cannot tell
        return False
    now = _start_time(pid)
    return _zombie(pid) or (started is not None and now is not None and now != started)


def _start_time(pid: int) -> int | None:
    """When process ``pid`` started (clock ticks since boot, /proc/PID/stat field 22), or None."""
    try:
        return int(Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[19])
    except (OSError, IndexError, ValueError):
        return None


def _zombie(pid: int) -> bool:
    """A child that ended and was not reaped yet still has a pid: it uses nothing any more."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] == "Z"
    except (OSError, IndexError):
        return False
