"""FMU archives: checked opening, safe extraction and the interface as cosim sees it.

An FMU is a zip archive. :func:`safe_extract` unpacks it so that no entry can escape the target
folder (no absolute paths, drive letters, ``..`` components or symbolic links) and no archive can
fill the disk (at most :data:`MAX_UNPACKED_BYTES` in all, at most :data:`MAX_COMPRESSION_RATIO`
to 1 for an entry above :data:`RATIO_CHECK_BYTES`: a zip bomb is refused before anything is
written), and
:func:`read_fmu_info` turns fmpy's model description (FMI 1.0, 2.0 or 3.0) into :class:`FMUInfo`:
the version, the interfaces and their identifiers and capabilities, the default experiment,
every variable as a :class:`~cosim.participants.fmu_variables.ModelVariable` (type, shape, start
value, direct-feedthrough dependencies from the ModelStructure) and the features of the FMU that
cosim does not support, each with its reason (``unsupported``).
"""

from __future__ import annotations

import hashlib
import logging
import stat
import zipfile
from dataclasses import dataclass, field, replace
from pathlib import Path, PurePosixPath

from cosim.errors import FMUError, UnsafeArchiveError
from cosim.master.participant import Variable
from cosim.master.values import FMI_TYPES, fmi_type_name
from cosim.participants.fmu_variables import Layout, ModelVariable

log = logging.getLogger("cosim.participants.fmu")

MAX_UNPACKED_BYTES = 4 * 1024**3  # the sum of the uncompressed sizes of an archive's entries
MAX_COMPRESSION_RATIO = 1000  # uncompressed / compressed size of one entry ...
RATIO_CHECK_BYTES = 1024**2  # ... checked for entries larger than this (small files compress well)

@dataclass(frozen=True)
class FMUInfo:
    """What cosim needs to know about an FMU, read from its modelDescription.xml."""

    path: Path
    fmi_version: int  # 1, 2 or 3
    model_name: str
    model_identifier: str  # of the Co-Simulation interface, else of Model Exchange
    token: str  # GUID (FMI 1 / 2) or instantiationToken (FMI 3)
    description: str
    generation_tool: str
    can_get_set_state: bool
    has_model_exchange: bool
    variables: dict[str, Variable]  # element name -> Variable, structural parameters at their start
    value_references: dict[str, int]  # model variable name -> value reference
    fmi3_types: dict[str, str]  # model variable name -> its FMI type (Float64, Int32, ..., FMI 1 / 2 too)
    default_step: float | None
    sha256: str
    validation_problems: tuple[str, ...] = ()  # fmpy's findings; reported, not fatal
    log_categories: tuple[str, ...] = ()
    model_variables: dict[str, ModelVariable] = field(default_factory=dict)
    has_co_simulation: bool = True
    me_model_identifier: str | None = None
    me_can_get_set_state: bool = False
    default_start: float | None = None
    default_stop: float | None = None
    default_tolerance: float | None = None
    enumerations: dict[str, dict[str, int]] = field(default_factory=dict)
    event_indicators: int = 0
    continuous_states: int = 0
    needs_completed_integrator_step: bool = True
    can_handle_variable_step: bool = True
    sampled_outputs: bool = False  # cosim's annotation of a sampled controller (recorded in the row of t_k)
    instantiate_once_per_process: bool = False
    unsupported: tuple[str, ...] = ()  # features cosim refuses, each with the reason
    binary_problems: dict[str, str] = field(default_factory=dict)  # interface -> why it cannot run here

    @property
    def interfaces(self) -> tuple[str, ...]:
        return tuple(name for name, present in (("co-simulation", self.has_co_simulation),
                                                ("model-exchange", self.has_model_exchange)) if present)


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
        check_members(path, members, target, max_bytes, max_ratio)
        target.mkdir(parents=True, exist_ok=True)
        archive.extractall(target, members)
    return target


def check_members(path: Path, members: list[zipfile.ZipInfo], target: Path | None = None,
                  max_bytes: int = MAX_UNPACKED_BYTES, max_ratio: float = MAX_COMPRESSION_RATIO) -> None:
    """The checks of :func:`safe_extract` without extracting (``cosim check`` makes them too):
    UnsafeArchiveError for an entry that would leave the folder, a total above ``max_bytes`` or
    an entry compressed more than ``max_ratio`` to 1."""
    target = Path(target).resolve() if target is not None else Path("/__cosim_check__")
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
            raise UnsafeArchiveError(f"refusing to extract {path}: entry '{info.filename}' {reason}")


def platform_folders(fmi_version: int) -> tuple[str, ...]:
    """The binaries/ folder names of this machine for an FMI version (FMI 1.0 / 2.0: linux64,
    win64, darwin64; FMI 3.0: x86_64-linux, ...), as fmpy looks them up."""
    import fmpy

    if fmi_version == 3:
        return (fmpy.platform_tuple,)
    return (fmpy.platform,)


def binary_problems(path: Path, fmi_version: int, identifiers: dict[str, str | None]) -> dict[str, str]:
    """Per interface (``co-simulation``, ``model-exchange``), why it cannot run on this machine:
    no modelIdentifier, or no shared library under binaries/<this platform>/."""
    import fmpy

    from cosim.participants.binary_format import HEADER_BYTES, load_problem

    suffix = fmpy.sharedLibraryExtension
    folders = platform_folders(fmi_version)
    problems = {}
    with zipfile.ZipFile(path) as archive:
        names = set(archive.namelist())
        for interface, identifier in identifiers.items():
            if not identifier:
                problems[interface] = f"its {interface} element has no modelIdentifier"
                continue
            wanted = [f"binaries/{folder}/{identifier}{suffix}" for folder in folders]
            present = [w for w in wanted if w in names]
            if not present:
                problems[interface] = _missing_binary(interface, wanted[0], names)
                continue
            with archive.open(present[0]) as binary:
                problem = load_problem(binary.read(HEADER_BYTES), present[0].split("/")[1])
            if problem:
                problems[interface] = f"{present[0]} {problem}"
    return problems


def _missing_binary(interface: str, wanted: str, names: set[str]) -> str:
    present = sorted({n.split("/")[1] for n in names if n.startswith("binaries/") and n.count("/") >= 2})
    sources = "; it has sources/: 'fmpy compile' builds the binary" if any(
        n.startswith("sources/") for n in names) else ""
    has = f"binaries for {', '.join(present)} only" if present else "no binaries"
    return f"no {interface} binary for this platform: {wanted} is missing (the FMU has {has}){sources}"


def _parse_start(text, fmi_type: str, is_array: bool):
    """The model description's start value as Python value(s) (a list for an array)."""
    if text is None:
        return None
    kind = FMI_TYPES[fmi_type].kind if fmi_type in FMI_TYPES else "String"
    parts = str(text).split() if is_array and kind != "String" else [text]

    def one(part):
        try:
            if kind == "Real":
                return float(part)
            if kind in ("Integer", "Enumeration"):
                return int(part)
            if kind in ("Boolean", "Clock"):
                return str(part).strip().lower() in ("true", "1")
            if kind == "Binary":
                return bytes.fromhex(str(part)) if isinstance(part, str) else bytes(part)
        except (TypeError, ValueError):
            return part  # reported by fmpy's validation; kept as written
        return part

    values = [one(p) for p in parts]
    return values if is_array else values[0]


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


def _model_variable(mv, fmi_version: int, depends, by_vr) -> ModelVariable:
    fmi_type = fmi_type_name(mv.type, fmi_version)
    dims = []
    for d in getattr(mv, "dimensions", None) or ():
        if d.start is not None:
            dims.append(int(d.start))
        else:
            dims.append(by_vr[d.valueReference].name if d.valueReference in by_vr else 0)
    unit = mv.unit or (mv.declaredType.unit if mv.declaredType is not None and hasattr(mv.declaredType, "unit")
                       else None) or ""
    declared = mv.declaredType.name if mv.declaredType is not None else None
    return ModelVariable(
        name=mv.name, vr=mv.valueReference, fmi_type=fmi_type, causality=mv.causality or "local",
        variability=mv.variability or "continuous", initial=mv.initial, unit=unit,
        description=mv.description or "", start=_parse_start(mv.start, fmi_type, bool(dims)),
        dimensions=tuple(dims), declared_type=declared,
        depends_on=depends.get(mv.name, ()) if mv.causality == "output" else (),
        sourceline=getattr(mv, "sourceline", None), min=_bound(mv, "min", fmi_type), max=_bound(mv, "max", fmi_type))


def _bound(mv, which: str, fmi_type: str):
    """The variable's ``min`` or ``max`` (else its declared type's) as a number, or None."""
    text = getattr(mv, which, None)
    if text is None and mv.declaredType is not None:
        text = getattr(mv.declaredType, which, None)
    if text is None or FMI_TYPES[fmi_type].kind not in ("Real", "Integer"):
        return None
    try:
        return float(text) if FMI_TYPES[fmi_type].kind == "Real" else int(str(text))
    except ValueError:
        return None


def _unsupported(md, fmi_version: int, model_variables: dict[str, ModelVariable]) -> tuple[str, ...]:
    """Features of the FMU that cosim cannot run, each with the reason (``cosim check`` lists them)."""
    found = []
    clocks = [v.name for v in model_variables.values() if v.fmi_type == "Clock"]
    if clocks:
        found.append(f"Clock variables ({', '.join(clocks)}): clocked partitions need FMI 3.0 Event Mode or "
                     f"Scheduled Execution, which cosim does not support")
    for v in model_variables.values():
        if v.is_array and v.kind in ("String", "Binary", "Clock"):
            found.append(f"'{v.name}' is an array of {v.fmi_type}: cosim supports arrays of numbers and booleans")
        if v.fmi_type not in FMI_TYPES:
            found.append(f"'{v.name}' has the type {v.fmi_type}, which cosim does not know")
    cs = md.coSimulation
    if fmi_version == 3 and cs is not None and getattr(cs, "hasEventMode", False) and clocks:
        found.append("Co-Simulation with Event Mode (hasEventMode) for its clocks: not supported")
    return tuple(found)


_INFO_CACHE: dict[tuple[str, int, int], FMUInfo] = {}


def read_fmu_info(path: Path | str) -> FMUInfo:
    """Read and check an FMU's model description; FMUError on any problem.

    The result is cached per process by path, size and modification time (FMUInfo is
    immutable), so the many runs of a sweep read each FMU once.
    """
    path = Path(path)
    check_archive(path)
    with zipfile.ZipFile(path) as archive:
        check_members(path, archive.infolist())  # what extraction would refuse, refused before it
    stat = path.stat()
    key = (str(path.resolve()), stat.st_size, stat.st_mtime_ns)
    if key not in _INFO_CACHE:
        _INFO_CACHE[key] = _read_fmu_info(path)
    info = _INFO_CACHE[key]
    return info if info.path == path else replace(info, path=path)


def _check_root(path: Path):
    """FMUError unless modelDescription.xml is well-formed XML whose root is fmiModelDescription
    with an fmiVersion of 1.0, 2.0 or 3.x (what fmpy needs before it can say anything useful)."""
    from lxml import etree

    with zipfile.ZipFile(path) as archive:
        data = archive.read("modelDescription.xml")
    parser = etree.XMLParser(resolve_entities=False, no_network=True, huge_tree=False)
    try:
        root = etree.fromstring(data, parser)
    except etree.XMLSyntaxError as exc:
        raise FMUError(f"invalid modelDescription.xml in {path}: not well-formed XML ({exc})") from None
    if root.tag != "fmiModelDescription":
        raise FMUError(f"invalid modelDescription.xml in {path}: the root element is <{root.tag}>, not "
                       f"<fmiModelDescription>")
    version = root.get("fmiVersion")
    if version is None:
        raise FMUError(f"invalid modelDescription.xml in {path}: no fmiVersion attribute")
    if not (version in ("1.0", "2.0") or version.startswith("3.")):
        raise FMUError(f"{path}: FMI {version!r} is not supported (FMI 1.0, 2.0 and 3.0 are)")
    return root


def _sampled_outputs(root) -> bool:
    """Does the model description carry cosim's annotation of a sampled controller (written by
    cosim.fmubuild.modeldescription and the controller export): outputs after doStep(t_k, h)
    computed from the inputs at t_k? FMI 2: VendorAnnotations/Tool[@name=cosim]; FMI 3:
    Annotations/Annotation[@type=cosim]."""
    found = root.xpath("VendorAnnotations/Tool[@name='cosim']/SampledOutputs"
                       " | Annotations/Annotation[@type='cosim']/SampledOutputs")
    return bool(found)


def _refuse_duplicate_names(path: Path, variables) -> None:
    """FMUError for the first variable name declared twice: FMI names are unique, and every later
    look-up by name would find one of the two (fmpy's validator only warns)."""
    first = {}
    for mv in variables:
        if mv.name in first:
            other = first[mv.name]
            raise FMUError(f"invalid modelDescription.xml in {path}: the variable name '{mv.name}' is declared "
                           f"twice, with value references {other.valueReference} (line {other.sourceline}) and "
                           f"{mv.valueReference} (line {mv.sourceline}); FMI variable names are unique")
        first[mv.name] = mv


def _read_fmu_info(path: Path) -> FMUInfo:
    import fmpy
    from fmpy.validation import validate_model_description

    root = _check_root(path)
    try:
        md = fmpy.read_model_description(str(path), validate=False)
    except (AttributeError, TypeError, KeyError, IndexError) as exc:  # fmpy tripped over missing parts
        raise FMUError(f"invalid modelDescription.xml in {path}: not a model description fmpy can read "
                       f"(it is missing an element or attribute the standard requires; fmpy: {type(exc).__name__})"
                       ) from exc
    except Exception as exc:  # fmpy raises plain Exception / lxml errors with a message
        raise FMUError(f"invalid modelDescription.xml in {path}: {exc}") from exc
    _refuse_duplicate_names(path, md.modelVariables)
    try:
        findings = tuple(validate_model_description(md))
    except Exception as exc:  # a validator crash must not hide a usable FMU
        findings = (f"fmpy's validation failed: {exc}",)
    for finding in findings:
        log.warning("%s: %s", path.name, finding)
    fmi_version = int(md.fmiVersion.split(".")[0])
    if fmi_version not in (1, 2, 3):
        raise FMUError(f"{path}: FMI {md.fmiVersion} is not supported (FMI 1.0, 2.0 and 3.0 are)")
    cs, me = md.coSimulation, md.modelExchange
    if cs is None and me is None:
        se = getattr(md, "scheduledExecution", None)
        raise FMUError(f"{path}: the FMU offers {'only Scheduled Execution, which' if se else 'no interface'} "
                       f"cosim does not support (it runs Co-Simulation and Model Exchange FMUs)")
    depends = _output_dependencies(md)
    by_vr = {mv.valueReference: mv for mv in md.modelVariables}
    model_variables = {mv.name: _model_variable(mv, fmi_version, depends, by_vr) for mv in md.modelVariables}
    token = md.guid if fmi_version < 3 else md.instantiationToken
    experiment = md.defaultExperiment

    def number(value):
        return float(value) if value not in (None, "") else None

    enumerations = {}
    for t in md.typeDefinitions:
        items = getattr(t, "items", None)
        if items:
            enumerations[t.name] = {item.name: int(item.value) for item in items}
    interface = cs or me
    return FMUInfo(
        path=path,
        fmi_version=fmi_version,
        model_name=md.modelName,
        model_identifier=interface.modelIdentifier,
        token=token or "",
        description=md.description or "",
        generation_tool=md.generationTool or "",
        can_get_set_state=bool(getattr(cs, "canGetAndSetFMUstate", False)) if cs else False,
        has_model_exchange=me is not None,
        variables=Layout(model_variables).variables,
        value_references={mv.name: mv.valueReference for mv in md.modelVariables},
        fmi3_types={name: mv.fmi_type for name, mv in model_variables.items()},
        default_step=number(experiment.stepSize) if experiment else None,
        sha256=sha256_of(path),
        validation_problems=findings,
        log_categories=tuple(c.name for c in md.logCategories),
        model_variables=model_variables,
        has_co_simulation=cs is not None,
        me_model_identifier=me.modelIdentifier if me is not None else None,
        me_can_get_set_state=bool(getattr(me, "canGetAndSetFMUstate", False)) if me else False,
        default_start=number(experiment.startTime) if experiment else None,
        default_stop=number(experiment.stopTime) if experiment else None,
        default_tolerance=number(experiment.tolerance) if experiment else None,
        enumerations=enumerations,
        event_indicators=int(md.numberOfEventIndicators or 0),
        continuous_states=int(md.numberOfContinuousStates or 0),
        needs_completed_integrator_step=bool(getattr(me, "needsCompletedIntegratorStep", True)) if me else True,
        can_handle_variable_step=bool(getattr(cs, "canHandleVariableCommunicationStepSize", True)) if cs else True,
        sampled_outputs=_sampled_outputs(root),
        instantiate_once_per_process=bool(getattr(interface, "canBeInstantiatedOnlyOncePerProcess", False)),
        unsupported=_unsupported(md, fmi_version, model_variables),
        binary_problems=binary_problems(path, fmi_version, {
            name: element.modelIdentifier for name, element in (("co-simulation", cs), ("model-exchange", me))
            if element is not None}),
    )
