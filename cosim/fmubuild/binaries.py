"""What a loader needs from an FMU's binaries, checked without running them (ELF, PE, Mach-O).

For every ``binaries/<folder>/<modelIdentifier><ext>`` of an FMU, read with LIEF (a maintained
reader of all three formats):

* the file format and architecture match the folder (``win64`` holds an x86_64 PE DLL,
  ``darwin64`` a Mach-O with an x86_64 and an arm64 slice, ...);
* every function the FMI version's header declares (``fmi2Functions.h`` / ``fmi3Functions.h``
  of fmpy's copy of the standard headers) is exported, under the name the importer looks up;
* the binary links nothing beyond the platform's C library: glibc's ``libc.so.6`` / ``libm.so.6``
  with every undefined symbol bound to a ``GLIBC_*`` version (an ELF shared library may
  otherwise keep an undefined symbol that fails only at load time); the Universal C Runtime and
  ``KERNEL32.dll`` on Windows; ``libSystem`` on macOS.

:func:`check_fmu_binaries` returns the problems as text (empty when the FMU is fine).
"""

from __future__ import annotations

import re
import zipfile
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from cosim.documents import scratch
from cosim.errors import FMUBuildError
from cosim.fmubuild.platforms import PLATFORMS

ALLOWED_LIBRARIES = {
    "linux": re.compile(r"^(libc\.so\.6|libm\.so\.6)$"),
    "windows": re.compile(r"^(kernel32\.dll|api-ms-win-crt-[a-z0-9-]+\.dll)$", re.IGNORECASE),
    "darwin": re.compile(r"^/usr/lib/libSystem\.B\.dylib$"),
}
_WEAK_ELF = {"__gmon_start__", "_ITM_deregisterTMCloneTable", "_ITM_registerTMCloneTable", "__cxa_finalize"}


@dataclass(frozen=True)
class BinaryInfo:
    """What :func:`inspect_binary` read from one shared library."""

    format: str                       # "ELF" | "PE" | "Mach-O"
    machines: tuple[str, ...]         # "x86_64", "aarch64" (several for a universal Mach-O)
    exported: frozenset[str]          # exported function names (Mach-O without the leading "_")
    libraries: tuple[str, ...]        # the libraries it needs
    unbound: tuple[str, ...]          # ELF: undefined symbols with no GLIBC version (not weak)


def _lief():
    try:
        import lief
    except ImportError:
        raise FMUBuildError("checking binaries needs LIEF: pip install lief (or cosim-fmu[cross])") from None
    lief.logging.disable()
    return lief


_MACHINES = {"X86_64": "x86_64", "AMD64": "x86_64", "AARCH64": "aarch64", "ARM64": "aarch64"}


def _machine(value) -> str:
    name = getattr(value, "name", str(value)).split(".")[-1]
    return _MACHINES.get(name, name.lower())


def inspect_binary(path: Path) -> BinaryInfo:
    """Read the format, architectures, exports and dependencies of the shared library ``path``."""
    lief = _lief()
    path = Path(path)
    if lief.is_macho(str(path)):
        fat = lief.MachO.parse(str(path))
        if fat is None:
            raise FMUBuildError(f"{path.name}: not a readable Mach-O file")
        slices = [fat.at(i) for i in range(fat.size)]
        exported = frozenset.intersection(*(frozenset(s.name[1:] if s.name.startswith("_") else s.name
                                                      for s in b.exported_symbols) for b in slices))
        libraries = tuple(sorted({lib.name for b in slices for lib in b.libraries
                                  if lib.command != lief.MachO.LoadCommand.TYPE.ID_DYLIB}))
        return BinaryInfo("Mach-O", tuple(_machine(b.header.cpu_type) for b in slices), exported, libraries, ())
    binary = lief.parse(str(path))
    if binary is None:
        raise FMUBuildError(f"{path.name}: not an ELF, PE or Mach-O file")
    if isinstance(binary, lief.PE.Binary):
        export = binary.get_export()
        exported = frozenset(e.name for e in export.entries) if export else frozenset()
        return BinaryInfo("PE", (_machine(binary.header.machine),), exported,
                          tuple(imp.name for imp in binary.imports), ())
    if isinstance(binary, lief.ELF.Binary):
        unbound = []
        # .gnu.version is parallel to .dynsym; a symbol's version read through imported_symbols
        # is lost in LIEF 0.17 (every symbol then looks unversioned), the parallel tables are not
        versions = list(binary.symbols_version)
        for index, symbol in enumerate(binary.dynamic_symbols):
            if symbol.shndx != 0 or not symbol.name:  # defined here (SHN_UNDEF is 0), or the null symbol
                continue
            version = versions[index] if index < len(versions) else None
            versioned = (version is not None and version.has_auxiliary_version
                         and version.symbol_version_auxiliary.name.startswith("GLIBC_"))
            weak = symbol.binding == lief.ELF.Symbol.BINDING.WEAK
            if not versioned and not weak and symbol.name not in _WEAK_ELF:
                unbound.append(symbol.name)
        return BinaryInfo("ELF", (_machine(binary.header.machine_type),),
                          frozenset(s.name for s in binary.exported_symbols), tuple(binary.libraries),
                          tuple(sorted(unbound)))
    raise FMUBuildError(f"{path.name}: unsupported binary format {binary.format}")


@lru_cache(maxsize=None)
def fmi_functions(fmi_version: int) -> frozenset[str]:
    """The functions ``fmi<N>Functions.h`` declares (``#define fmi2DoStep fmi2FullName(fmi2DoStep)``)."""
    import fmpy

    header = Path(fmpy.__file__).parent / "c-code" / f"fmi{fmi_version}Functions.h"
    names = re.findall(rf"#define\s+(fmi{fmi_version}\w+)\s+fmi{fmi_version}FullName\(", header.read_text())
    if not names:
        raise FMUBuildError(f"no function declarations found in {header}")
    return frozenset(names)


def _folder_platforms(folder: str, fmi_version: int):
    """The platforms whose binaries belong in binaries/<folder> for this FMI version."""
    return [p for p in PLATFORMS.values() if p.folder(fmi_version) == folder]


def check_binary(path: Path, folder: str, fmi_version: int) -> list[str]:
    """The problems of one binary in ``binaries/<folder>/`` (empty: a loader finds what it needs)."""
    expected = _folder_platforms(folder, fmi_version)
    if not expected:
        return [f"binaries/{folder}: not a platform folder of FMI {fmi_version}.0"]
    info = inspect_binary(path)
    where = f"binaries/{folder}/{path.name}"
    problems = []
    formats = {"linux": "ELF", "windows": "PE", "darwin": "Mach-O"}
    system = expected[0].system
    if info.format != formats[system]:
        problems.append(f"{where}: is {info.format}, expected {formats[system]}")
    allowed = {p.machine for p in expected}  # darwin64 of FMI 2: either or both (universal) slices
    if not info.machines or not set(info.machines) <= allowed or len(set(info.machines)) != len(info.machines):
        problems.append(f"{where}: built for {', '.join(info.machines) or 'no architecture'}, expected "
                        f"{' and/or '.join(sorted(allowed))}")
    missing = sorted(fmi_functions(fmi_version) - info.exported)
    if missing:
        problems.append(f"{where}: does not export {len(missing)} FMI function(s): {', '.join(missing[:8])}"
                        + (" ..." if len(missing) > 8 else ""))
    foreign = [lib for lib in info.libraries if not ALLOWED_LIBRARIES[system].match(lib)]
    if foreign:
        problems.append(f"{where}: needs libraries beyond the C library: {', '.join(foreign)}")
    if info.unbound:
        problems.append(f"{where}: undefined symbols no library provides: {', '.join(info.unbound[:8])}")
    return problems


def fmu_binaries(fmu: Path) -> dict[str, str]:
    """``binaries/<folder>`` -> file name, for every shared library in the FMU."""
    with zipfile.ZipFile(fmu) as archive:
        names = archive.namelist()
    found = {}
    for name in names:
        parts = name.split("/")
        if len(parts) == 3 and parts[0] == "binaries" and parts[2].endswith((".so", ".dll", ".dylib")):
            found[parts[1]] = parts[2]
    return found


def check_fmu_binaries(fmu: Path) -> list[str]:
    """The problems of every binary in the FMU archive ``fmu`` (see the module docstring)."""
    from fmpy import read_model_description

    fmi_version = int(read_model_description(str(fmu)).fmiVersion.split(".")[0])
    problems = []
    with scratch.temporary("cosim-binaries-") as tmp, zipfile.ZipFile(fmu) as archive:
        for folder, name in sorted(fmu_binaries(fmu).items()):
            target = Path(tmp) / folder / name
            target.parent.mkdir(parents=True)
            target.write_bytes(archive.read(f"binaries/{folder}/{name}"))
            problems += check_binary(target, folder, fmi_version)
    return problems
