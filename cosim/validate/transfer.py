"""Files that travel with a suite's runs to Dask workers that share no file system with the client.

A run needs files besides its run file's text (which travels in the :class:`RunTask`): its FMUs,
SSP archives and the CSV files of its sources. On a cluster the workers may not see the client's
folders (another machine, or another Unix user), so every such file goes to the cluster once, by
content: the client scatters its bytes to every worker (:func:`scatter_files`; a file that
several runs share is sent once, and a worker that dies does not take the only copy), each run names the files it
needs by the client's path and that hash, and the worker writes each file it has not written yet
into its own cache, ``<tmp>/cosim-files-<uid>/<sha256>/<name>``, then runs the task with the
paths in its spec replaced by the cached copies
(:func:`cosim.validate.execute.execute_remote`). Results come back in the
:class:`~cosim.validate.execute.RunOutcome` (Parquet bytes), or go to the suite's ``results_url``
through fsspec.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from dataclasses import replace
from pathlib import Path

from cosim.validate.suite import RunTask, apply_variant, parsed_run
from cosim.validate.suite import _file_hash as file_hash


def task_files(task: RunTask) -> list[Path]:
    """Every file the run of ``task`` reads: FMUs, SSP archives, source CSV files (as the client names them)."""
    spec = apply_variant(parsed_run(task.run_text, task.run_file), task)
    files: list[Path] = []
    for p in spec.participants:
        for path in (p.fmu, p.ssp, *(s.file for s in p.signals)):
            if path is not None and Path(path) not in files:
                files.append(Path(path))
    return files


def scatter_files(client, tasks: list[RunTask]) -> dict[str, dict[str, tuple[str, object]]]:
    """Send every file the tasks need to the cluster, once per content; per task label, the
    files it needs: client path -> (sha256, the Dask future of the bytes). A file that does not
    exist is left out (the run then reports it as it would locally)."""
    by_hash: dict[str, object] = {}
    hashes: dict[Path, str] = {}
    needs: dict[str, dict[str, tuple[str, object]]] = {}
    for task in tasks:
        needs[task.label] = {}
        for path in task_files(task):
            if not path.is_file():
                continue
            if path not in hashes:
                hashes[path] = file_hash(path)  # computed once already for the runs' digests
            digest = hashes[path]
            if digest not in by_hash:
                # on every worker: a worker that dies with a crashing run must not take the only
                # copy with it (the nanny's new worker fetches it from the others)
                by_hash[digest] = client.scatter(path.read_bytes(), hash=True, broadcast=True)
            needs[task.label][str(path)] = (digest, by_hash[digest])
    return needs


def cache_folder() -> Path:
    """This worker's cache of transferred files (per Unix user)."""
    uid = os.getuid() if hasattr(os, "getuid") else "user"
    return Path(tempfile.gettempdir()) / f"cosim-files-{uid}"


def materialise(files: dict[str, tuple[str, bytes]]) -> dict[str, str]:
    """Write each file into this worker's cache unless it is there; client path -> local path.
    The bytes are checked against their hash (a file is written whole, under a temporary name)."""
    mapping = {}
    for client_path, (digest, data) in files.items():
        folder = cache_folder() / digest
        target = folder / Path(client_path).name
        if not target.is_file():
            if hashlib.sha256(data).hexdigest() != digest:
                raise ValueError(f"{client_path}: the bytes received do not match their SHA-256 {digest}")
            folder.mkdir(parents=True, exist_ok=True)
            tmp = target.with_name(f"{target.name}.{os.getpid()}.tmp")
            tmp.write_bytes(data)
            os.replace(tmp, target)
        mapping[client_path] = str(target)
    return mapping


def relocated(spec, mapping: dict[str, str]):
    """The run spec with every file path of ``mapping`` replaced by its local copy."""
    def local(path):
        return Path(mapping[str(path)]) if path is not None and str(path) in mapping else path

    participants = tuple(replace(p, fmu=local(p.fmu), ssp=local(p.ssp),
                                 signals=tuple(replace(s, file=local(s.file)) for s in p.signals))
                         for p in spec.participants)
    return replace(spec, participants=participants)
