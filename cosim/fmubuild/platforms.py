"""The platforms an FMU's binaries are built for, and the folder each goes to.

=================  ==================  ======================  ========  =========================
platform (FMI 3)   FMI 1/2 folder      zig target              library   loader the binary needs
=================  ==================  ======================  ========  =========================
x86_64-linux       ``linux64``         x86_64-linux-gnu.2.17   ``.so``   glibc >= 2.17, libm
aarch64-linux      ``aarch64-linux``   aarch64-linux-gnu.2.17  ``.so``   glibc >= 2.17, libm
x86_64-windows     ``win64``           x86_64-windows-gnu      ``.dll``  the Universal C Runtime
x86_64-darwin      ``darwin64`` (*)    x86_64-macos.10.15      ``.dylib`` libSystem
aarch64-darwin     ``darwin64`` (*)    aarch64-macos.11.0      ``.dylib`` libSystem
=================  ==================  ======================  ========  =========================

FMI 3.0 names a folder per platform tuple. FMI 1.0 and 2.0 name ``linux64``, ``win64`` and
``darwin64`` only; (*) both macOS binaries go into ``darwin64`` as one universal (fat) Mach-O
file, as FMI 2 FMUs for macOS usually carry them (fmpy loads ``darwin64`` on either Mac).
FMI 2 has no folder for aarch64 Linux, so that binary goes to the FMI 3 tuple's folder
``aarch64-linux``; an FMI 2 importer that looks only in ``linux64`` on an aarch64 machine (fmpy
0.3 does) does not find it there, and the FMI 3 FMU is the one to give such a partner.

``native`` is the machine's own platform, built with the machine's C compiler; the others are
cross-compiled with zig (the ``ziglang`` package from PyPI: ``pip install cosim-fmu[cross]``).
"""

from __future__ import annotations

import platform as _platform_module
import sys
from dataclasses import dataclass

from cosim.errors import FMUBuildError


@dataclass(frozen=True)
class Platform:
    """One target platform of an FMU's binaries."""

    name: str          # the FMI 3 platform tuple, e.g. "x86_64-windows"
    fmi2_folder: str   # the FMI 1 / 2 folder under binaries/
    zig_target: str    # `zig cc -target ...`
    extension: str     # ".so", ".dll", ".dylib"
    machine: str       # the architecture as binary checks report it: "x86_64" | "aarch64"
    system: str        # "linux" | "windows" | "darwin"

    def folder(self, fmi_version: int) -> str:
        """binaries/<folder> for this FMI version."""
        return self.name if fmi_version >= 3 else self.fmi2_folder


PLATFORMS: dict[str, Platform] = {p.name: p for p in (
    Platform("x86_64-linux", "linux64", "x86_64-linux-gnu.2.17", ".so", "x86_64", "linux"),
    Platform("aarch64-linux", "aarch64-linux", "aarch64-linux-gnu.2.17", ".so", "aarch64", "linux"),
    Platform("x86_64-windows", "win64", "x86_64-windows-gnu", ".dll", "x86_64", "windows"),
    Platform("x86_64-darwin", "darwin64", "x86_64-macos.10.15", ".dylib", "x86_64", "darwin"),
    Platform("aarch64-darwin", "darwin64", "aarch64-macos.11.0", ".dylib", "aarch64", "darwin"),
)}


def native_platform() -> Platform:
    """The platform of this machine (the one the machine's C compiler builds for)."""
    machine = _platform_module.machine().lower()
    arch = "aarch64" if machine in ("aarch64", "arm64") else "x86_64" if machine in ("x86_64", "amd64") else machine
    system = ("windows" if sys.platform.startswith("win") else "darwin" if sys.platform == "darwin"
              else "linux" if sys.platform.startswith("linux") else sys.platform)
    name = f"{arch}-{system}"
    if name not in PLATFORMS:
        raise FMUBuildError(f"this machine's platform {name} is not one cosim builds FMUs for "
                            f"({', '.join(PLATFORMS)})")
    return PLATFORMS[name]


def resolve_platforms(spec: str | list[str] | tuple[str, ...] | None) -> tuple[Platform, ...]:
    """``native`` (default), ``all`` or a comma-separated list of platform tuples (``native`` may
    be one of them), in the table's order, the native platform first."""
    if spec is None:
        spec = "native"
    items = [s.strip() for s in (spec.split(",") if isinstance(spec, str) else spec) if s.strip()]
    if not items:
        raise FMUBuildError("--platforms needs 'native', 'all' or a list of platforms")
    native = native_platform()
    chosen: set[str] = set()
    for item in items:
        if item == "all":
            chosen.update(PLATFORMS)
        elif item == "native":
            chosen.add(native.name)
        elif item in PLATFORMS:
            chosen.add(item)
        else:
            raise FMUBuildError(f"unknown platform '{item}': use native, all or any of {', '.join(PLATFORMS)}")
    return tuple(sorted((PLATFORMS[n] for n in chosen), key=lambda p: (p is not native, list(PLATFORMS).index(p.name))))
