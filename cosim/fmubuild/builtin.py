"""cosim's plant FMUs by name: ``fmu: builtin:VehicleLongitudinal`` in a run file or a suite.

A built-in name is a plant of ``fmus/`` (``cosim.resources.data_dir("fmus")``): ``NAME`` is its
FMI 2.0 FMU, ``NAME-fmi3`` its FMI 3.0 one. :func:`builtin_fmu` returns the file, from the first
place that has it built from the current sources:

1. the build folder (``cosim.resources.build_dir()``: ``fmus/build/`` of a checkout, the user
   cache folder when installed), where an FMU carries a ``.sources`` stamp with the digest of the
   sources it was built from;
2. the prebuilt FMUs of a release wheel (``fmus/prebuilt/``, every platform, stamped as a whole
   in ``SOURCES.sha256``), if one has binaries for this machine: no C compiler needed;
3. else it is built now into the build folder (the machine's C compiler), under a file lock so
   that two processes starting together build it once.

The digest (:func:`source_digest`) covers every source file of ``fmus/`` and the code generator
(``cosim/fmubuild/*.py``): editing a plant's model.c rebuilds it on its next use.
"""

from __future__ import annotations

import contextlib
import hashlib
import sys
from functools import lru_cache
from pathlib import Path

from cosim import resources
from cosim.errors import FMUBuildError, did_you_mean

PREFIX = "builtin:"
_SKIPPED = ("build", "prebuilt")  # build outputs inside fmus/, not sources
PREBUILT_STAMP = "SOURCES.sha256"


class UnknownBuiltinError(FMUBuildError):
    """``builtin:NAME`` names no plant of cosim's."""


def is_builtin(reference: str) -> bool:
    return str(reference).startswith(PREFIX)


def builtin_names() -> tuple[str, ...]:
    """Every built-in FMU name: each plant's ``NAME`` (FMI 2.0) and ``NAME-fmi3`` (FMI 3.0)."""
    return _names(resources.data_dir("fmus"))


@lru_cache(maxsize=4)
def _names(source: Path) -> tuple[str, ...]:
    from cosim.fmubuild.build import available_models
    from cosim.fmubuild.reader import load_definition

    names = []
    for plant in available_models(source):
        versions = load_definition(source / plant / "model.yaml").fmi_versions
        names += [plant] * (2 in versions) + [f"{plant}-fmi3"] * (3 in versions)
    return tuple(names)


def split_name(name: str) -> tuple[str, int]:
    """``"VehicleLongitudinal-fmi3"`` -> ``("VehicleLongitudinal", 3)``."""
    return (name[: -len("-fmi3")], 3) if name.endswith("-fmi3") else (name, 2)


def unknown_message(name: str) -> str:
    names = builtin_names()
    plants = sorted({split_name(n)[0] for n in names})
    return (f"no built-in FMU named {name!r}{did_you_mean(name, names)}; the built-in FMUs are "
            f"{', '.join(plants)} (FMI 2.0), each also as NAME-fmi3 (FMI 3.0)")


def builtin_fmu(reference: str) -> Path:
    """The FMU file of ``builtin:NAME`` (or plain ``NAME``), built first if no built copy is current.

    Raises :class:`UnknownBuiltinError` for a name that is not a plant (with a did-you-mean and the
    list), :class:`~cosim.errors.FMUBuildError` when it must be built and cannot be (no C compiler).
    """
    name = str(reference)[len(PREFIX):] if is_builtin(reference) else str(reference)
    name = name.strip()
    if name not in builtin_names():
        raise UnknownBuiltinError(unknown_message(name))
    return _resolve(*split_name(name))


def _resolve(plant: str, version: int) -> Path:
    """Checked at every use (a stat of the sources, a stamp read): an edited source or a cleaned
    cache is seen by a long-lived process too."""
    from cosim.fmubuild.build import fmu_path

    digest = source_digest()
    built = fmu_path(resources.build_dir(), plant, version)
    if _stamp_of(built) == digest:
        return built
    prebuilt = fmu_path(resources.prebuilt_dir(), plant, version)
    if prebuilt.is_file() and _prebuilt_digest() == digest and has_native_binary(prebuilt, version):
        return prebuilt
    if resources.installed():
        print(f"cosim: building {plant} from cosim's sources into {built.parent} (first use)", file=sys.stderr)
    build_plants([plant])
    return built


def build_plants(names: list[str] | None = None, **options) -> list:
    """Build plants ``names`` (default: all, and the zoo) into the build folder with
    :func:`cosim.fmubuild.build_all` and stamp each FMU with the sources' digest; ``options`` go
    to ``build_all`` (force, jobs, platforms). Returns its results."""
    from cosim.fmubuild.build import build_all

    folder = resources.build_dir()
    folder.mkdir(parents=True, exist_ok=True)
    with _locked(folder):
        results = build_all(names, source_dir=resources.data_dir("fmus"), build_dir=folder, **options)
        digest = source_digest()
        for result in results:
            result.path.with_name(result.path.name + ".sources").write_text(digest)
    return results


def _stamp_of(fmu: Path) -> str:
    stamp = fmu.with_name(fmu.name + ".sources")
    return stamp.read_text() if stamp.is_file() and fmu.is_file() else ""


def _prebuilt_digest() -> str:
    stamp = resources.prebuilt_dir() / PREBUILT_STAMP
    return stamp.read_text().strip() if stamp.is_file() else ""


@contextlib.contextmanager
def _locked(folder: Path):
    """An exclusive lock on ``folder`` (POSIX; building needs a POSIX compiler anyway)."""
    try:
        import fcntl
    except ImportError:  # Windows: no compiler build, the prebuilt FMUs are used
        yield
        return
    with open(folder / ".build.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


def has_native_binary(fmu: Path, fmi_version: int) -> bool:
    """Does the FMI ``fmi_version`` FMU have a binary for this machine (its platform folder)?"""
    from cosim.fmubuild.binaries import fmu_binaries
    from cosim.fmubuild.platforms import native_platform

    return native_platform().folder(fmi_version) in fmu_binaries(fmu)


def source_digest() -> str:
    """sha256 over what cosim ships to build its plants from: every source file of ``fmus/``
    (build outputs excluded) and the code generator ``cosim/fmubuild/*.py``. (Not the FMI headers,
    which come from the installed fmpy: a newer fmpy must not make a release wheel's prebuilt
    FMUs look stale. The build folder's own input hashes, cosim.fmubuild.build, include them.)
    Recomputed only when a file's size or modification time changed."""
    source = resources.data_dir("fmus")
    files = [p for p in sorted(source.rglob("*")) if p.is_file() and p.relative_to(source).parts[0] not in _SKIPPED]
    files += sorted(Path(__file__).parent.glob("*.py"))
    return _digest(source, tuple((path, *_stat(path)) for path in files))


def _stat(path: Path) -> tuple[int, int]:
    info = path.stat()
    return info.st_size, info.st_mtime_ns


@lru_cache(maxsize=8)
def _digest(source: Path, files: tuple) -> str:
    digest = hashlib.sha256()
    for path, _size, _mtime in files:
        label = path.relative_to(source) if path.is_relative_to(source) else Path("cosim/fmubuild") / path.name
        digest.update(label.as_posix().encode() + b"\0" + hashlib.sha256(path.read_bytes()).digest())
    return digest.hexdigest()


def write_prebuilt(platforms: str = "all", jobs: int = 2) -> Path:
    """Build every plant and the stepping loop for ``platforms`` into ``fmus/prebuilt/`` and stamp
    it (``cosim build-fmus --prebuilt``, run before building a release wheel, which ships it)."""
    from cosim.fmubuild.build import available_models, build_all
    from cosim.fmubuild.loop import build_loops

    source = resources.data_dir("fmus")
    folder = resources.prebuilt_dir()
    folder.mkdir(parents=True, exist_ok=True)
    (folder / PREBUILT_STAMP).unlink(missing_ok=True)
    build_all(available_models(source), jobs=jobs, source_dir=source, build_dir=folder, platforms=platforms)
    build_loops(platforms, source_dir=source, build_dir=folder)
    (folder / PREBUILT_STAMP).write_text(source_digest() + "\n")
    return folder


def fmu_reference(text: str, base: Path) -> Path:
    """The FMU a run file's ``fmu:`` names: ``builtin:NAME`` (:func:`builtin_fmu`), else a path
    relative to the file's folder ``base``."""
    import os

    if is_builtin(text):
        return builtin_fmu(text)
    return Path(os.path.normpath(Path(base) / text))
