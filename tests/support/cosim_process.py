"""``cosim`` as a separate process, for tests of what only a process can show: hard stops, signals,
crashes, locks, resource limits and broken pipes."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

from project import ROOT

# ``cosim ARGS`` with the build folder (cosim.resources.build_dir) pointed at argv[1]: a test that
# must build (not reuse the checkout's fmus/build) builds into a folder of its own.
_BUILD_INTO = """import sys
from pathlib import Path

import cosim.resources as resources

resources.build_dir = lambda: Path(sys.argv[1])
from cosim.cli import main

sys.exit(main(sys.argv[2:]))
"""


def command(*args: str, build_dir: Path | None = None) -> list[str]:
    """The argv of ``cosim ARGS`` (building into ``build_dir`` when given)."""
    if build_dir is not None:
        return [sys.executable, "-c", _BUILD_INTO, str(build_dir), *args]
    return [sys.executable, "-m", "cosim.cli", *args]


def run(*args: str, timeout: float = 120, build_dir: Path | None = None, **kwargs) -> subprocess.CompletedProcess:
    """Run ``cosim ARGS`` to its end; stdout and stderr as text."""
    return subprocess.run(command(*args, build_dir=build_dir), capture_output=True, text=True, timeout=timeout,
                          cwd=ROOT, **kwargs)


def _default_sigint() -> None:
    # A shell without job control starts background jobs with SIGINT ignored, and a child keeps
    # that; the tests send SIGINT on purpose, so the child gets the default (Python's handler).
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def start(*args: str, build_dir: Path | None = None, **kwargs) -> subprocess.Popen:
    """Start ``cosim ARGS`` in the background (stdout and stderr captured as text)."""
    return subprocess.Popen(command(*args, build_dir=build_dir), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, cwd=ROOT, preexec_fn=_default_sigint, **kwargs)


def wait_for(condition, timeout: float = 60.0, what: str = "condition"):
    """Poll ``condition()`` until it returns something true; fail after ``timeout`` seconds."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        time.sleep(0.05)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


def run_json(folder: Path) -> dict:
    return json.loads((folder / "run.json").read_text())


def running(folder: Path) -> bool:
    """True once the run in ``folder`` has written run.json with status "running"."""
    try:
        return run_json(folder).get("status") == "running"
    except (OSError, ValueError):
        return False


def children(pid: int) -> list[int]:
    """The pids whose parent is ``pid`` (from /proc)."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            found.append(int(entry.name))
    return found


def alive(pid: int) -> bool:
    """True while ``pid`` exists and is not a zombie."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def descendants(pid: int) -> list[int]:
    result, todo = [], [pid]
    while todo:
        for child in children(todo.pop()):
            result.append(child)
            todo.append(child)
    return result
