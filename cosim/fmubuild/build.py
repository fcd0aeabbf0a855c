"""Compile, stage and zip the plant FMUs; skip the ones whose inputs did not change.

For each plant in ``fmus/<Name>/`` and each FMI version the build

1. loads the definition (model.yaml) and generates modelDescription.xml, variables.h/.c and, for
   FMI 3.0, sources/buildDescription.xml;
2. hashes every input (framework and model sources, generated files, FMI headers, the generator's
   own code, the compiler's identity and flags); if ``<fmu>.input-hash`` beside the FMU holds the
   same hash, the FMU is left untouched (``rebuilt=False``);
3. otherwise stages ``modelDescription.xml``, ``sources/`` and ``binaries/<platform>/<Name><ext>``
   in a temporary folder, compiles with the machine's C compiler (``$CC``, else cc/gcc/clang) and
   zips it deterministically into ``fmus/build/<Name>.fmu`` (FMI 2.0) or ``<Name>-fmi3.fmu``.

``platforms`` (``cosim build-fmus --platforms native|all|LIST``) adds binaries for other platforms,
cross-compiled with zig (:mod:`cosim.fmubuild.platforms`, :mod:`cosim.fmubuild.cross`) and
checked for what a loader needs (:mod:`cosim.fmubuild.binaries`). The stamp beside the FMU
records the platforms it holds, so a native build keeps an FMU built for more platforms from the
same inputs. The conformance zoo (test FMUs, never shipped) is built for the native platform only.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import time
import zipfile
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Literal

from cosim import resources
from cosim.documents import scratch
from cosim.errors import FMUBuildError
from cosim.fmubuild.ccode import variables_c, variables_h
from cosim.fmubuild.definition import ModelDefinition
from cosim.fmubuild.modeldescription import (
    fmi1_model_description,
    fmi2_model_description,
    fmi3_build_description,
    fmi3_model_description,
)
from cosim.fmubuild.platforms import Platform, native_platform, resolve_platforms
from cosim.fmubuild.reader import load_definition
from cosim.fmubuild.reporting import report

FMIVersion = Literal[1, 2, 3]

# Bump when the layout of the FMU changes in a way the file contents would not show.
BUILD_FORMAT = "1"

CFLAGS = ("-std=c99", "-O2", "-fPIC", "-shared", "-fvisibility=hidden",
          "-Wall", "-Wextra", "-Wpedantic", "-Werror")
LIBS = ("-lm",)
# Third-party C a model carries in its sources/ folder (the generated OSQP solver of a native
# controller) is compiled with its own warnings off: -Werror stays for our code only.
THIRD_PARTY_CFLAGS = ("-std=c99", "-O2", "-fPIC", "-fvisibility=hidden", "-w")

FRAMEWORK_HEADERS = ("fmu_core.h", "fmu_types.h", "model.h")
FMI_HEADERS = {
    1: ("fmi1Functions.h",),
    2: ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h"),
    3: ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h"),
}


@dataclass(frozen=True)
class BuildResult:
    """One built (or up-to-date) FMU."""

    name: str
    fmi_version: FMIVersion
    path: Path
    rebuilt: bool
    input_hash: str
    group: Literal["plant", "zoo"] = "plant"  # zoo: the conformance FMUs of fmus/zoo/
    interface: str | None = None  # FMI 1.0: co_simulation | model_exchange (one FMU each)


@dataclass(frozen=True)
class _Target:
    definition: ModelDefinition
    fmi_version: FMIVersion
    files: dict[str, bytes]       # path inside the FMU -> content (everything but the binary)
    sources: tuple[str, ...]      # C files to compile, relative to sources/
    path: Path
    input_hash: str
    group: str = "plant"
    interface: str | None = None  # FMI 1.0 only
    platforms: tuple[Platform, ...] = ()  # empty: the native platform only
    third_party: tuple[str, ...] = ()  # C files of the model's sources/ folder (THIRD_PARTY_CFLAGS)


ZOO = "zoo"  # fmus/zoo/<Name>/: the conformance zoo (FMI features, not plants), built into build/zoo/


def default_source_dir() -> Path:
    """The fmus/ source folder: the installed package's data, or the checkout's (cosim.resources)."""
    from cosim import resources

    return resources.data_dir("fmus")


def default_build_dir(source_dir: Path | None = None) -> Path:
    """Where builds of ``source_dir`` go: for cosim's own sources ``cosim.resources.build_dir()``
    (``fmus/build/`` of a checkout, the user cache when installed), else ``source_dir/build``."""
    from cosim import resources

    if source_dir is None or Path(source_dir).resolve() == default_source_dir().resolve():
        return resources.build_dir()
    return Path(source_dir) / "build"


def available_models(source_dir: Path | None = None) -> list[str]:
    """Names of the plants in ``source_dir`` (folders with a model.yaml)."""
    source_dir = Path(source_dir) if source_dir else default_source_dir()
    return sorted(p.parent.name for p in source_dir.glob("*/model.yaml"))


def available_zoo(source_dir: Path | None = None) -> list[str]:
    """Names of the conformance-zoo models in ``source_dir/zoo``."""
    source_dir = Path(source_dir) if source_dir else default_source_dir()
    return sorted(p.parent.name for p in (source_dir / ZOO).glob("*/model.yaml"))


def fmu_path(build_dir: Path, name: str, fmi_version: FMIVersion, group: str = "plant",
             interface: str | None = None) -> Path:
    """``<Name>.fmu`` (FMI 2.0), ``<Name>-fmi3.fmu``, ``<Name>-fmi1-cs.fmu`` / ``-fmi1-me.fmu``."""
    folder = Path(build_dir) / ZOO if group == "zoo" else Path(build_dir)
    if fmi_version == 1:
        return folder / f"{name}-fmi1-{'cs' if interface == 'co_simulation' else 'me'}.fmu"
    return folder / (f"{name}.fmu" if fmi_version == 2 else f"{name}-fmi3.fmu")


def build_all(names: list[str] | None = None, force: bool = False, jobs: int = 2,
              source_dir: Path | None = None, build_dir: Path | None = None,
              platforms: str | list[str] | None = "native") -> list[BuildResult]:
    """Build the FMI 2.0 and FMI 3.0 FMUs of the plants ``names`` (default: all).

    Parameters
    ----------
    names : plant folder names in ``source_dir``; ``None`` builds every plant.
    force : rebuild even when the input hash is unchanged.
    jobs : number of compilers run in parallel.
    source_dir : the folder with ``framework/`` and one folder per plant (default: the repository's
        ``fmus/``).
    build_dir : where the FMUs go (default: :func:`default_build_dir`: ``fmus/build/`` in a
        checkout, the user cache folder when installed, ``<source_dir>/build`` for other sources).
    platforms : ``native`` (this machine, its C compiler), ``all`` or a list of platform tuples
        (:data:`cosim.fmubuild.platforms.PLATFORMS`); plants only, the zoo is always native.

    Returns one :class:`BuildResult` per FMU: the plants by name, then the conformance zoo of
    ``source_dir/zoo/`` (built into ``build_dir/zoo/``), each FMI 2.0 before 3.0 (a model whose
    definition says ``fmi_versions: [3]`` has only the FMI 3.0 FMU). Raises
    :class:`~cosim.errors.FMUBuildError` for an unknown plant, an invalid definition, a missing
    compiler or a compile error (with the compiler's output).
    """
    source_dir = Path(source_dir) if source_dir else default_source_dir()
    if not (source_dir / "framework").is_dir():
        raise FMUBuildError(f"{source_dir} has no framework/ folder: pass the fmus/ source folder as source_dir")
    build_dir = Path(build_dir) if build_dir else default_build_dir(source_dir)
    if not isinstance(jobs, int) or jobs < 1:
        raise FMUBuildError(f"jobs must be an integer >= 1, not {jobs!r}")
    plants, zoo = available_models(source_dir), available_zoo(source_dir)
    available = plants + zoo
    selected = available if names is None else list(dict.fromkeys(names))
    unknown = [n for n in selected if n not in available]
    if unknown:
        raise FMUBuildError(f"unknown plant(s) {', '.join(unknown)}: {source_dir} has {', '.join(available)}")
    compiler = find_compiler()
    chosen = resolve_platforms(platforms)
    if any(p != native_platform() for p in chosen):
        from cosim.fmubuild.cross import zig_version

        zig_version()  # FMUBuildError now, naming the package, rather than one per FMU
    targets = []
    for name in selected:
        group = "zoo" if name in zoo and name not in plants else "plant"
        model_dir = source_dir / ZOO / name if group == "zoo" else source_dir / name
        definition = load_definition(model_dir / "model.yaml")
        for version in definition.fmi_versions:
            for interface in (definition.interfaces if version == 1 else (None,)):
                targets.append(_target(definition, version, source_dir, model_dir, build_dir, compiler, group,
                                       interface, chosen if group == "plant" else ()))
    for folder in {t.path.parent for t in targets}:
        folder.mkdir(parents=True, exist_ok=True)
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        return list(pool.map(lambda t: _build(t, compiler, force), targets))


def build_model(model_dir: Path, build_dir: Path, platforms: str | list[str] | None = "native",
                source_dir: Path | None = None, force: bool = False) -> list[BuildResult]:
    """Build the FMUs of one model folder anywhere (``model.yaml``, ``model.c`` and optionally a
    ``sources/`` folder of extra C files and headers, compiled as third-party code) on the
    framework of ``source_dir`` (default: the repository's ``fmus/``) into ``build_dir``: how a
    native controller FMU is built from the folder :mod:`cosim.export.native_controller` writes."""
    source_dir = Path(source_dir) if source_dir else default_source_dir()
    if not (source_dir / "framework").is_dir():
        raise FMUBuildError(f"{source_dir} has no framework/ folder: pass the fmus/ source folder as source_dir")
    model_dir, build_dir = Path(model_dir), Path(build_dir)
    compiler = find_compiler()
    chosen = resolve_platforms(platforms)
    definition = load_definition(model_dir / "model.yaml")
    targets = [_target(definition, version, source_dir, model_dir, build_dir, compiler, "plant", None, chosen)
               for version in definition.fmi_versions if version != 1]
    build_dir.mkdir(parents=True, exist_ok=True)
    return [_build(t, compiler, force) for t in targets]


@lru_cache(maxsize=None)
def find_compiler() -> tuple[str, str]:
    """(path, identity) of the C compiler: ``$CC`` or the first of cc, gcc, clang on PATH."""
    if sys.platform.startswith("win"):
        raise FMUBuildError("cosim build-fmus needs a POSIX C compiler (cc/gcc/clang); on Windows build "
                            "the binaries from an FMU's sources/ with 'fmpy compile' (see docs/fmus.md)")
    candidates = [os.environ["CC"]] if os.environ.get("CC") else ["cc", "gcc", "clang"]
    for candidate in candidates:
        path = shutil.which(candidate)
        if path:
            try:
                out = subprocess.run([path, "--version"], capture_output=True, text=True, timeout=30)
            except (OSError, subprocess.TimeoutExpired) as exc:
                raise FMUBuildError(f"C compiler {path} does not run: {exc}") from exc
            return path, (out.stdout.splitlines() or ["unknown"])[0]
    raise FMUBuildError(f"no C compiler found (tried {', '.join(candidates)}; set CC)")


def _fmi_header_dir() -> Path:
    import fmpy

    return Path(fmpy.__file__).parent / "c-code"


def _platform(fmi_version: FMIVersion) -> tuple[str, str]:
    """(binaries/ folder, library extension) of the native build."""
    native = native_platform()
    return native.folder(fmi_version), native.extension


def _target(d: ModelDefinition, fmi_version: FMIVersion, source_dir: Path, model_dir: Path, build_dir: Path,
            compiler: tuple[str, str], group: str, interface: str | None = None,
            platforms: tuple[Platform, ...] = ()) -> _Target:
    framework = source_dir / "framework"
    extra = sorted((model_dir / "sources").glob("*.[ch]")) if (model_dir / "sources").is_dir() else []
    third_party = tuple(f.name for f in extra if f.suffix == ".c")
    sources = (f"fmi{fmi_version}Functions.c", "fmu_core.c", "variables.c", "model.c", *third_party)
    files: dict[str, bytes] = {f"sources/{f.name}": _read(f) for f in extra}
    documentation = model_dir / "documentation"
    if documentation.is_dir():  # e.g. the licences of third-party code (FMI 3: documentation/licenses/)
        files.update({f"documentation/{f.relative_to(documentation).as_posix()}": _read(f)
                      for f in sorted(documentation.rglob("*")) if f.is_file()})
    # cosim's licence in every FMU: FMI 3.0's documentation/licenses/ (FMI 2.0 FMUs carry it at the
    # same place in their documentation/ folder), beside any third-party notices of the model's
    files["documentation/licenses/LICENSE.txt"] = _read(resources.license_file())
    for name in (f"fmi{fmi_version}Functions.c", "fmu_core.c", *FRAMEWORK_HEADERS):
        files[f"sources/{name}"] = _read(framework / name)
    files["sources/model.c"] = _read(model_dir / "model.c")
    for name in FMI_HEADERS[fmi_version]:
        files[f"sources/{name}"] = _read(_fmi_header_dir() / name)
    files["sources/variables.h"] = variables_h(d, fmi_version, interface).encode()
    files["sources/variables.c"] = variables_c(d, fmi_version, interface).encode()
    if fmi_version == 1:
        files["modelDescription.xml"] = fmi1_model_description(d, interface).encode()
    elif fmi_version == 2:
        files["modelDescription.xml"] = fmi2_model_description(d, list(sources)).encode()
    else:
        files["modelDescription.xml"] = fmi3_model_description(d).encode()
        files["sources/buildDescription.xml"] = fmi3_build_description(d, list(sources)).encode()
    digest = hashlib.sha256()
    for part in (BUILD_FORMAT, str(fmi_version), str(interface), _platform(fmi_version), compiler, CFLAGS, LIBS):
        digest.update(repr(part).encode() + b"\0")
    for name in sorted(files):
        digest.update(name.encode() + b"\0" + hashlib.sha256(files[name]).digest())
    for generator in sorted(Path(__file__).parent.glob("*.py")):
        digest.update(generator.name.encode() + b"\0" + hashlib.sha256(generator.read_bytes()).digest())
    return _Target(d, fmi_version, files, sources, fmu_path(build_dir, d.name, fmi_version, group, interface),
                   digest.hexdigest(), group, interface, platforms, third_party)


def _read(path: Path) -> bytes:
    try:
        return path.read_bytes()
    except OSError as exc:
        raise FMUBuildError(f"cannot read {path}: {exc}") from exc


def _hash_file(path: Path) -> Path:
    return path.with_name(path.name + ".input-hash")


def _platform_record(platforms: tuple[Platform, ...]) -> str:
    """The stamp's second line: the platforms an FMU holds and, for cross builds, the zig version."""
    cross = [p for p in platforms if p != native_platform()]
    zig = ""
    if cross:
        from cosim.fmubuild.cross import zig_version

        zig = f" zig {zig_version()}"
    return "platforms: " + ",".join(p.name for p in platforms) + zig


def _up_to_date(t: _Target, platforms: tuple[Platform, ...]) -> bool:
    """Same inputs, and at least the requested platforms (with the same zig) already inside."""
    stamp = _hash_file(t.path)
    if not (t.path.is_file() and stamp.is_file()):
        return False
    lines = stamp.read_text().splitlines()
    if not lines or lines[0].strip() != t.input_hash:
        return False
    built = lines[1] if len(lines) > 1 else f"platforms: {native_platform().name}"
    names, _, zig = built.removeprefix("platforms: ").partition(" zig ")
    wanted = _platform_record(platforms).removeprefix("platforms: ").partition(" zig ")[2]
    return {p.name for p in platforms} <= set(names.split(",")) and (not wanted or zig == wanted)


def _build(t: _Target, compiler: tuple[str, str], force: bool) -> BuildResult:
    platforms = t.platforms or (native_platform(),)
    if not force and _up_to_date(t, platforms):
        return BuildResult(t.definition.name, t.fmi_version, t.path, False, t.input_hash, t.group, t.interface)
    stamp = _hash_file(t.path)
    started = time.perf_counter()
    cross = len(platforms) > 1 or platforms[0] != native_platform()  # zig: minutes, which must not look hung
    if cross:  # a native build takes about a second: build-fmus lists it when done
        report(f"{t.path.name}: building for {', '.join(p.name for p in platforms)}")
    with scratch.temporary(f"cosim-fmu-{t.definition.name}-") as tmp:
        stage = Path(tmp)
        for name, content in t.files.items():
            (stage / name).parent.mkdir(parents=True, exist_ok=True)
            (stage / name).write_bytes(content)
        binaries = _compile_platforms(t, compiler[0], stage, platforms)
        if cross:
            _check_binaries(t, stage, binaries)
        partial = t.path.with_name(f".{t.path.name}.{os.getpid()}.partial")
        _zip(stage, sorted([*t.files, *binaries]), partial)
        stamp.unlink(missing_ok=True)
        os.replace(partial, t.path)
    stamp.write_text(t.input_hash + "\n" + _platform_record(platforms) + "\n")
    if cross:
        report(f"{t.path.name}: built in {time.perf_counter() - started:.1f} s")
    return BuildResult(t.definition.name, t.fmi_version, t.path, True, t.input_hash, t.group, t.interface)


def _compile_platforms(t: _Target, cc: str, stage: Path, platforms: tuple[Platform, ...]) -> list[str]:
    """Compile the binary of every platform into the stage; the FMU paths of the binaries. Two
    macOS platforms of an FMI 1/2 FMU share ``darwin64``: one universal file of both."""
    from cosim.fmubuild.cross import clean_side_files, fat_macho

    by_folder: dict[str, list[Platform]] = {}
    for p in platforms:
        by_folder.setdefault(p.folder(t.fmi_version), []).append(p)
    written = []
    for folder, group in by_folder.items():
        binary = f"binaries/{folder}/{t.definition.name}{group[0].extension}"
        (stage / binary).parent.mkdir(parents=True)
        if len(group) == 1:
            _compile_reported(t, cc, stage, stage / binary, group[0], len(platforms) > 1)
        else:
            slices = []
            for p in group:
                thin = stage / "thin" / p.name / Path(binary).name
                thin.parent.mkdir(parents=True)
                _compile_reported(t, cc, stage, thin, p, True)
                slices.append(thin.read_bytes())
            (stage / binary).write_bytes(fat_macho(slices))
        clean_side_files(stage / binary)
        written.append(binary)
    return written


def _check_binaries(t: _Target, stage: Path, binaries: list[str]) -> None:
    from cosim.fmubuild.binaries import check_binary

    problems = []
    for binary in binaries:
        problems += check_binary(stage / binary, binary.split("/")[1], t.fmi_version)
    if problems:
        raise FMUBuildError(f"{t.path.name}: the binaries are not loadable as built:\n  " + "\n  ".join(problems))


def _compile_reported(t: _Target, cc: str, stage: Path, output: Path, target: Platform, each: bool) -> None:
    """:func:`_compile`, with a line as it starts and ends when ``each`` (an FMU of several platforms)."""
    started = time.perf_counter()
    if each:
        report(f"{t.path.name}: compiling for {target.name}")
    _compile(t, cc, stage, output, target)
    if each:
        report(f"{t.path.name}: {target.name} compiled in {time.perf_counter() - started:.1f} s")


def _compile(t: _Target, cc: str, stage: Path, output: Path, target: Platform | None = None) -> None:
    """Compile the FMU's sources into ``output``: with ``cc`` for the native platform, with zig
    for any other. Third-party sources are compiled to objects first, with their own flags."""
    sources_dir = stage / "sources"
    native = target is None or target == native_platform()
    if native:
        compiler, where = [cc, *CFLAGS], "the C compiler"
        third_party_compiler = [cc, *THIRD_PARTY_CFLAGS]
    else:
        from cosim.fmubuild.cross import zig_command

        compiler, where = zig_command(target, CFLAGS, output), f"zig for {target.name}"
        third_party_compiler = [c for c in zig_command(target, THIRD_PARTY_CFLAGS, output)
                                if not c.startswith("-Wl,")]
    objects: list[str] = []
    if t.third_party:  # compiled to objects in their own folder: in one run by cc, file by file by zig
        object_dir = output.parent / f".{output.stem}-objects"
        object_dir.mkdir()
        objects = [str(object_dir / f"{Path(name).stem}.o") for name in t.third_party]
        if native:
            _run_compiler(t, [*third_party_compiler, "-c", "-I", str(sources_dir),
                              *(str(sources_dir / name) for name in t.third_party)], sources_dir, where, cwd=object_dir)
        else:  # zig cc writes only the first object of several -c files: one run per file, two at a time
            commands = [[*third_party_compiler, "-c", "-I", str(sources_dir), str(sources_dir / name), "-o", obj]
                        for name, obj in zip(t.third_party, objects)]
            with ThreadPoolExecutor(max_workers=2) as pool:
                list(pool.map(lambda command: _run_compiler(t, command, sources_dir, where), commands))
    own = [s for s in t.sources if s not in t.third_party]
    _run_compiler(t, [*compiler, "-I", str(sources_dir), *(str(sources_dir / s) for s in own), *objects,
                      "-o", str(output), *LIBS], sources_dir, where)
    if objects:
        shutil.rmtree(Path(objects[0]).parent)


def _run_compiler(t: _Target, command: list[str], sources_dir: Path, where: str, cwd: Path | None = None) -> None:
    try:
        result = subprocess.run(command, capture_output=True, text=True, timeout=600, cwd=cwd)
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise FMUBuildError(f"{t.path.name}: cannot run {where}: {exc}") from exc
    if result.returncode != 0:
        output_text = (result.stderr + result.stdout).replace(str(sources_dir) + os.sep, "sources/")
        raise FMUBuildError(f"{t.path.name}: compiling {t.definition.name} (FMI {t.fmi_version}.0) with {where} "
                            f"failed with exit code {result.returncode}:\n{output_text.rstrip()}")


def _zip(stage: Path, names: list[str], target: Path) -> None:
    """A reproducible zip: sorted entries, fixed timestamps and permissions."""
    with zipfile.ZipFile(target, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for name in names:
            info = zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = (0o755 if name.startswith("binaries/") else 0o644) << 16
            zf.writestr(info, (stage / name).read_bytes())
