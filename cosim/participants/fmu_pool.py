"""Reuse of loaded FMUs across runs in one process (sweep workers).

Loading an FMU costs an unzip, a ``dlopen`` and an instantiation. A sweep worker runs many runs of
the same FMUs, so when the pool is enabled (:func:`enable`) a participant that terminates cleanly
hands its instance back instead of freeing it, and the next participant of the same FMU (same
sha256) and instance name takes it, calls ``fmi2Reset`` / ``fmi3Reset`` (back to the state after
instantiation) and sets its own parameters. An instance whose run failed is freed, never reused.

The pool is per process and off by default; :func:`cosim.validate.execute.execute_task` turns it
on in sweep workers. ``statistics()`` counts loads and reuses (the sweep benchmark reports them).
"""

from __future__ import annotations

import atexit
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cosim.documents import scratch
from cosim.master.calls import foreign_code_folder


@dataclass
class PooledFMU:
    """A loaded, instantiated FMU and what keeps it alive (callbacks, extraction folder)."""

    fmu: Any
    unzip_dir: Path
    keepalive: dict[str, Any] = field(default_factory=dict)


_enabled = False
_atexit_registered = False
_free: dict[tuple[str, str], list[PooledFMU]] = defaultdict(list)
_stats = {"loaded": 0, "reused": 0}


def enable(on: bool = True) -> None:
    """Turn reuse on (or off, freeing every pooled instance).

    When on, the pooled instances and their extraction folders are also freed when the process
    exits normally (a worker that is killed leaves its folders in the temporary directory).
    """
    global _enabled, _atexit_registered
    _enabled = on
    if on and not _atexit_registered:
        atexit.register(clear)
        _atexit_registered = True
    if not on:
        clear()


def enabled() -> bool:
    return _enabled


def acquire(sha256: str, instance_name: str) -> PooledFMU | None:
    """A pooled instance of this FMU and name, or None (the caller loads one)."""
    if not _enabled:
        return None
    entries = _free.get((sha256, instance_name))
    if entries:
        _stats["reused"] += 1
        return entries.pop()
    return None


def note_loaded() -> None:
    _stats["loaded"] += 1


def release(sha256: str, instance_name: str, entry: PooledFMU) -> bool:
    """Keep ``entry`` for reuse; False (caller frees it) when the pool is off."""
    if not _enabled:
        return False
    _free[(sha256, instance_name)].append(entry)
    return True


def clear() -> None:
    """Free every pooled instance and remove its extraction folder."""
    for entries in _free.values():
        for entry in entries:
            try:
                entry.fmu.freeInstance()
            except Exception:  # noqa: BLE001 - best effort at shutdown
                pass
            foreign_code_folder(entry.unzip_dir, inside=False)  # freed: none of its Python runs any more
            scratch.remove(entry.unzip_dir)
    _free.clear()


def discard_files() -> None:
    """Remove the pooled extraction folders without calling into any FMU (a process about to
    end by ``os._exit``, whose FMU may be stuck)."""
    for entries in _free.values():
        for entry in entries:
            scratch.remove(entry.unzip_dir)


def statistics() -> dict[str, int]:
    """Loads and reuses since the process started, and the instances pooled now."""
    return {**_stats, "pooled": sum(len(entries) for entries in _free.values())}
