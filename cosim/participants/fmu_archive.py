"""FMU archives: checked opening, safe extraction and the interface as cosim sees it.

An FMU is a zip archive. :func:`safe_extract` unpacks it so that no entry can escape the target
folder (no absolute paths, drive letters, ``..`` components or symbolic links) and no archive can
fill the disk (at most :data:`MAX_UNPACKED_BYTES` in all, at most :data:`MAX_COMPRESSION_RATIO`
to 1 for an entry above :data:`RATIO_CHECK_BYTES`: a zip bomb is refused before anything is
written), and
:func:`read_fmu_info` turns fmpy's model description into :class:`FMUInfo`: the FMI version,
identifiers, the Co-Simulation capability and every variable as a :class:`cosim.master.participant.Variable`
with units and direct-feedthrough dependencies from the ModelStructure.
"""

from __future__ import annotations

import hashlib
import logging
import stat
import zipfile
from dataclasses import dataclass, replace
from pathlib import Path, PurePosixPath

from cosim.errors import FMUError, UnsafeArchiveError
from cosim.master.participant import Variable

log = logging.getLogger("cosim.participants.fmu")

MAX_UNPACKED_BYTES = 4 * 1024**3  # the sum of the uncompressed sizes of an archive's entries
MAX_COMPRESSION_RATIO = 1000  # uncompressed / compressed size of one entry ...
RATIO_CHECK_BYTES = 1024**2  # ... checked for entries larger than this (small files compress well)

_FMI3_TYPES = {
    "Float64": "Real", "Float32": "Real",
    "Int8": "Integer", "UInt8": "Integer", "Int16": "Integer", "UInt16": "Integer",
    "Int32": "Integer", "UInt32": "Integer", "Int64": "Integer", "UInt64": "Integer",
    "Boolean": "Boolean", "String": "String", "Enumeration": "Enumeration",
}


@dataclass(frozen=True)
class FMUInfo:
    """What cosim needs to know about an FMU, read from its modelDescription.xml."""

    path: Path
    fmi_version: int
    model_name: str
    model_identifier: str
    token: str  # GUID (FMI 2) or instantiationToken (FMI 3)
    description: str
    generation_tool: str
    can_get_set_state: bool
    has_model_exchange: bool
    variables: dict[str, Variable]
    value_references: dict[str, int]
    fmi3_types: dict[str, str]  # FMI 3 variable type per name (Float64, Int32, ...)
    default_step: float | None
    sha256: str
    validation_problems: tuple[str, ...] = ()  # fmpy's findings; reported, not fatal
    log_categories: tuple[str, ...] = ()


def sha256_of(path: Path) -> str:
    """Hex sha256 of a file."""
    digest = hashlib.sha256()
    with open(path, "rb") as stream:
        for block in iter(lambda: stream.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def check_archive(path: Path) -> None:
    """Raise FMUError unless ``path`` is an existing zip file holding a modelDescription.xml."""
    if not path.exists():
        raise FMUError(f"FMU file not found: {path}")
    if not path.is_file():
        raise FMUError(f"FMU path is not a file: {path}")
    if not zipfile.is_zipfile(path):
        raise FMUError(f"not an FMU (not a zip archive): {path}")
    with zipfile.ZipFile(path) as archive:
        if "modelDescription.xml" not in archive.namelist():
            raise FMUError(f"not an FMU (no modelDescription.xml at the top of the archive): {path}")


def _unsafe_reason(info: zipfile.ZipInfo) -> str | None:
    name = info.filename
    if "\\" in name:
        return "contains a backslash"
    if name.startswith("/") or (len(name) > 1 and name[1] == ":"):
        return "is an absolute path"
    if any(part == ".." for part in PurePosixPath(name).parts):
        return "contains '..'"
    mode = info.external_attr >> 16
    if stat.S_ISLNK(mode):
        return "is a symbolic link"
    return None


def safe_extract(path: Path, target: Path, fmu: bool = True, max_bytes: int = MAX_UNPACKED_BYTES,
                 max_ratio: float = MAX_COMPRESSION_RATIO) -> Path:
    """Extract the FMU at ``path`` into ``target``; no entry may escape ``target``.

    Raises :class:`UnsafeArchiveError` naming the first offending entry before anything is
    written: an entry that would leave ``target``, an archive that unpacks to more than
    ``max_bytes``, or an entry above :data:`RATIO_CHECK_BYTES` compressed more than
    ``max_ratio`` to 1. (The sizes are the archive's declared ones; :mod:`zipfile` never writes
    more than an entry declares.) ``fmu=False`` unpacks another zip archive (an .ssp) with the
    same safety checks, without requiring a modelDescription.xml (the caller checks the
    archive's content).
    """
    if fmu:
        check_archive(path)
    target = Path(target).resolve()
    with zipfile.ZipFile(path) as archive:
        members = archive.infolist()
        total = 0
        for info in members:
            total += info.file_size
            if total > max_bytes:
                raise UnsafeArchiveError(
                    f"refusing to extract {path}: it unpacks to more than {max_bytes} bytes (at entry "
                    f"'{info.filename}', {info.file_size} bytes)")
            if info.file_size > RATIO_CHECK_BYTES and info.file_size > max_ratio * max(info.compress_size, 1):
                raise UnsafeArchiveError(
                    f"refusing to extract {path}: entry '{info.filename}' is compressed "
                    f"{info.file_size / max(info.compress_size, 1):.0f}:1 ({info.compress_size} -> "
                    f"{info.file_size} bytes), more than {max_ratio:g}:1 (a zip bomb?)")
            reason = _unsafe_reason(info)
            destination = (target / info.filename).resolve()
            if reason is None and not destination.is_relative_to(target):
                reason = "resolves outside the extraction folder"
            if reason:
                raise UnsafeArchiveError(
                    f"refusing to extract {path}: entry '{info.filename}' {reason}")
        target.mkdir(parents=True, exist_ok=True)
        archive.extractall(target, members)
    return target


def _variable_from(mv, fmi_version: int, depends: dict[str, tuple[str, ...] | None]) -> Variable:
    type_ = _FMI3_TYPES.get(mv.type, mv.type) if fmi_version == 3 else mv.type
    unit = mv.unit or (mv.declaredType.unit if mv.declaredType is not None else None) or ""
    start = mv.start
    if start is not None and type_ == "Real":
        try:
            start = float(start)
        except (TypeError, ValueError):
            pass
    return Variable(
        name=mv.name,
        causality=mv.causality,
        type=type_,
        unit=unit,
        description=mv.description or "",
        start=start,
        variability=mv.variability or "continuous",
        depends_on=depends.get(mv.name, ()) if mv.causality == "output" else (),
    )


def _output_dependencies(md) -> dict[str, tuple[str, ...] | None]:
    """Direct dependencies of each output on inputs, from ModelStructure (None = unknown)."""
    result: dict[str, tuple[str, ...] | None] = {}
    for unknown in md.outputs:
        if unknown.dependencies is None:
            result[unknown.variable.name] = None
        else:
            result[unknown.variable.name] = tuple(
                v.name for v in unknown.dependencies if v.causality == "input")
    return result


_INFO_CACHE: dict[tuple[str, int, int], FMUInfo] = {}


def read_fmu_info(path: Path | str) -> FMUInfo:
    """Read and check an FMU's model description; FMUError on any problem.

    The result is cached per process by path, size and modification time (FMUInfo is
    immutable), so the many runs of a sweep read each FMU once.
    """
    path = Path(path)
    check_archive(path)
    stat = path.stat()
    key = (str(path.resolve()), stat.st_size, stat.st_mtime_ns)
    if key not in _INFO_CACHE:
        _INFO_CACHE[key] = _read_fmu_info(path)
    info = _INFO_CACHE[key]
    return info if info.path == path else replace(info, path=path)


def _read_fmu_info(path: Path) -> FMUInfo:
    import fmpy
    from fmpy.validation import validate_model_description

    try:
        md = fmpy.read_model_description(str(path), validate=False)
    except Exception as exc:  # fmpy raises plain Exception / lxml errors
        raise FMUError(f"invalid modelDescription.xml in {path}: {exc}") from exc
    try:
        findings = tuple(validate_model_description(md))
    except Exception as exc:  # a validator crash must not hide a usable FMU
        findings = (f"fmpy's validation failed: {exc}",)
    for finding in findings:
        log.warning("%s: %s", path.name, finding)
    fmi_version = int(md.fmiVersion.split(".")[0])
    if fmi_version not in (2, 3):
        raise FMUError(f"{path}: FMI {md.fmiVersion} is not supported (FMI 2.0 and 3.0 are)")
    if md.coSimulation is None:
        raise FMUError(f"{path}: the FMU has no Co-Simulation interface (Model Exchange only)")
    depends = _output_dependencies(md)
    variables = {mv.name: _variable_from(mv, fmi_version, depends) for mv in md.modelVariables}
    cs = md.coSimulation
    token = md.guid if fmi_version == 2 else md.instantiationToken
    step = md.defaultExperiment.stepSize if md.defaultExperiment else None
    return FMUInfo(
        path=path,
        fmi_version=fmi_version,
        model_name=md.modelName,
        model_identifier=cs.modelIdentifier,
        token=token or "",
        description=md.description or "",
        generation_tool=md.generationTool or "",
        can_get_set_state=bool(cs.canGetAndSetFMUstate),
        has_model_exchange=md.modelExchange is not None,
        variables=variables,
        value_references={mv.name: mv.valueReference for mv in md.modelVariables},
        fmi3_types={mv.name: mv.type for mv in md.modelVariables} if fmi_version == 3 else {},
        default_step=float(step) if step is not None else None,
        sha256=sha256_of(path),
        validation_problems=findings,
        log_categories=tuple(c.name for c in md.logCategories),
    )
