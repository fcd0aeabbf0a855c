"""``cosim run --isolate``: the run in a child process, and a report of how that process ended.

An FMU that segfaults, aborts or calls ``exit()`` ends the process that loaded it; nothing in
that process can report it. With ``--isolate`` the command starts ``python -m cosim.cli run ...``
(the same arguments, without ``--isolate``) as a child and waits. The child writes a progress
record to a file the parent names (``COSIM_PROGRESS_FILE``): the results folder and grid when the
run starts, the number of completed steps after every step (one store into a shared mapping), and
every 10 ms the participant call in progress (from the run guard's thread); the child also sends
Python's ``faulthandler`` dump (which names the labelled call, see
:mod:`cosim.master.calls`) to a file. When the child ends without finishing its run.json, the
parent completes it: ``status: "crashed"`` with a ``crash`` record (the signal or exit code,
the participant and call in progress, the last completed step as last seen), merges the Parquet
parts that reached the disk, and prints one line that says all of it. The exit code is 1 for a
crash, else the child's.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path
from typing import Any

from cosim.documents import scratch
from cosim.documents.outputs import replace_text
from cosim.errors import ResultsWriteError

PROGRESS_ENV = "COSIM_PROGRESS_FILE"
FAULT_ENV = "COSIM_FAULT_FILE"
RECORD_BYTES = 4096


class ProgressReporter:
    """Writes the progress record (JSON, padded to RECORD_BYTES) at offset 0 of ``path``, and the
    number of completed steps as an int64 right after it, through a shared mapping: one store
    per step (:meth:`step_done`), exact even when the process dies in the next step."""

    def __init__(self, path: str):
        import mmap

        self._fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o600)
        os.ftruncate(self._fd, RECORD_BYTES + 8)
        self._map = mmap.mmap(self._fd, RECORD_BYTES + 8)
        self._steps = memoryview(self._map)[RECORD_BYTES:].cast("q")
        self._steps[0] = -1
        self.fields: dict[str, Any] = {}
        self._last = b""

    def step_done(self, step: int) -> None:
        self._steps[0] = step

    @property
    def counter_address(self) -> int:
        """The address of the completed-steps counter (the compiled loop stores into it after
        every step: exact, also between two chunks)."""
        import ctypes

        return ctypes.addressof(ctypes.c_int64.from_buffer(self._map, RECORD_BYTES))

    def __call__(self, **fields: Any) -> None:
        self.fields.update(fields)
        data = json.dumps(self.fields, default=str).encode()[:RECORD_BYTES]
        if data != self._last:
            os.pwrite(self._fd, data.ljust(RECORD_BYTES), 0)
            self._last = data


_reporter: ProgressReporter | None = None


def child_reporter() -> ProgressReporter | None:
    """The progress reporter of this process if it is an isolated run's child, else None."""
    global _reporter
    path = os.environ.get(PROGRESS_ENV)
    if path and _reporter is None:
        _reporter = ProgressReporter(path)
    return _reporter if path else None


def enable_fault_dump() -> None:
    """Dump the Python stacks on a fatal signal (SIGSEGV, SIGABRT, SIGBUS, SIGFPE, SIGILL): to the
    isolated child's fault file, else to stderr. The labelled calls name participant and call."""
    import faulthandler

    from cosim.master import compiled

    path = os.environ.get(FAULT_ENV)
    if path:
        dump = open(path, "w")  # noqa: SIM115 - open for the process' life
        faulthandler.enable(dump, all_threads=False)
        compiled.crash_fd = dump.fileno()  # the compiled loop's crash note goes there too
    elif sys.stderr is not None:
        try:
            faulthandler.enable(sys.stderr, all_threads=False)
            compiled.crash_fd = sys.stderr.fileno()
        except (ValueError, OSError):  # stderr without a file descriptor (an embedding application)
            pass


def _read_progress(path: Path) -> dict[str, Any]:
    try:
        data = path.read_bytes()
        record = json.loads(data[:RECORD_BYTES].rstrip(b" \x00") or b"{}")
    except (OSError, ValueError):
        return {}
    if len(data) >= RECORD_BYTES + 8:
        steps = int.from_bytes(data[RECORD_BYTES:RECORD_BYTES + 8], sys.byteorder, signed=True)
        if steps >= 0:
            record["steps_done"] = steps
    return record


def _call_in_dump(dump: str) -> tuple[str, str] | None:
    """The innermost labelled call of a faulthandler dump (most recent call first)."""
    from cosim.master.calls import call_of

    for line in dump.splitlines():
        line = line.strip()
        if line.startswith("File ") and " in " in line:
            found = call_of(line.rsplit(" in ", 1)[1])
            if found is not None:
                return found
    return None


def how_it_ended(returncode: int) -> tuple[str, dict[str, Any]]:
    """A phrase and a record for a child's return code (negative: killed by that signal)."""
    if returncode < 0:
        name = signal.Signals(-returncode).name
        description = signal.strsignal(-returncode) or name
        return f"was killed by {name} ({description.lower()})", {"signal": name, "exit_code": returncode}
    return f"exited with code {returncode}", {"exit_code": returncode}


def run_isolated(argv: list[str]) -> int:
    """Run ``cosim run`` with ``argv`` (without ``--isolate``) in a child; report a crash."""
    with scratch.temporary("cosim-isolate-") as folder:
        progress_file, fault_file = Path(folder) / "progress.json", Path(folder) / "fault.txt"
        env = {**os.environ, PROGRESS_ENV: str(progress_file), FAULT_ENV: str(fault_file)}
        child = subprocess.Popen([sys.executable, "-m", "cosim.cli", "run", *argv], env=env)
        returncode = _wait(child)
        scratch.sweep_stale()  # the folders of a child that crashed (its pid is gone)
        progress = _read_progress(progress_file)
        dump = fault_file.read_text(errors="replace") if fault_file.exists() else ""
    out = progress.get("out")
    finished = progress.get("finished", False)
    if finished or out is None and returncode in (0, 1, 2):
        return returncode  # the child ended its run itself (or never started one: a usage error)
    if returncode >= 128 and not dump:  # a signal the child handled as an interrupt (SIGTERM -> 143)
        return returncode
    return _report_crash(returncode, progress, dump, Path(out) if out else None)


def _wait(child: subprocess.Popen) -> int:
    """Wait for the child; SIGINT reaches it through the terminal, SIGTERM / SIGHUP are passed on."""
    def forward(signum, frame):
        child.send_signal(signum)

    previous = {}
    for name in ("SIGINT", "SIGTERM", "SIGHUP"):
        signum = getattr(signal, name, None)
        if signum is not None:
            previous[signum] = signal.signal(signum, signal.SIG_IGN if name == "SIGINT" else forward)
    try:
        return child.wait()
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


def _report_crash(returncode: int, progress: dict[str, Any], dump: str, out: Path | None) -> int:
    from cosim.runtime.crash import crash_record, in_participant, position

    phrase, how = how_it_ended(returncode)
    participant, call = _call_in_dump(dump) or (progress.get("participant"), progress.get("call"))
    done = progress.get("steps_done")
    written = _run_json(out)  # as the child last wrote it
    phase = written.get("phase")
    start, step = progress.get("start"), progress.get("step_size")
    time = start + done * step if done is not None and start is not None and step else None
    steps, time = position(done, progress.get("total"), time, phase)
    record = crash_record(participant, call, done, time, **how)
    kept = ""
    if out is not None:
        complete = phase == "terminate" and written.get("results_complete") is True
        kept = f"; every row is in {out}" if complete else f"; results so far in {out}"
        _complete_run_json(out, written, record, dump)
        _merge_parquet_parts(out)
    ended = "before the run ended" if phase != "terminate" else "while the participants were terminated"
    print(f"cosim run: the run's process {phrase}{in_participant(participant, call)}{steps}, {ended}{kept}",
          file=sys.stderr)
    if dump and participant is None:
        print(dump.rstrip(), file=sys.stderr)
    return 1


def _run_json(out: Path | None) -> dict[str, Any]:
    """run.json of a run that did not end itself, as its process last wrote it ({} if none): its
    ``phase`` (``"terminate"``: every step done, the participants were being terminated and
    freed) and ``results_complete``."""
    if out is None:
        return {}
    try:
        record = json.loads((out / "run.json").read_text())
    except (OSError, ValueError):
        return {}
    return record if isinstance(record, dict) else {}


def _complete_run_json(out: Path, metadata: dict[str, Any], record: dict[str, Any], dump: str) -> None:
    """run.json (``metadata``, as the child last wrote it) completed as a crash with ``record``."""
    path = out / "run.json"
    metadata = dict(metadata)
    if metadata.get("status") not in (None, "running"):
        return
    metadata.update(status="crashed", crash=record,  # complete only as the child last counted it
                    results_complete=metadata.get("phase") == "terminate" and metadata.get("results_complete") is True)
    metadata.setdefault("steps_completed", record.get("steps_completed"))
    if dump:
        metadata["crash"]["fault_dump"] = dump.strip().splitlines()[-40:]
    try:  # as read: strict JSON; never through a link at run.json or run.json.tmp
        replace_text(path, json.dumps(metadata, indent=2, default=str) + "\n")
    except ResultsWriteError:
        pass


def _merge_parquet_parts(out: Path) -> None:
    from cosim.observers.sinks import merge_parquet_parts

    try:
        merge_parquet_parts(out / "results.parquet")
    except Exception:  # noqa: BLE001 - the parts stay readable where they are
        pass
