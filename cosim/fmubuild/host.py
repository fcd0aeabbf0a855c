"""The C host (``fmus/host/cosim_host.c``): built for a platform, and how to run it there.

The host is a Jacobi master in C99 (see the comment at the top of its source) that loads FMI 2.0
Co-Simulation FMUs and writes CSV, with no Python in the process. :func:`build_host` compiles it
like the FMUs (the machine's C compiler for the native platform, zig for the others) into
``<build_dir>/host/<platform>/``; :func:`host_command` is the command line that runs it on this
Linux machine: directly, under ``qemu-aarch64`` (aarch64 Linux, with Debian's ``libc6:arm64``
for the loader) or under ``wine`` (Windows).
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
from pathlib import Path

from cosim.errors import FMUBuildError
from cosim.fmubuild.platforms import Platform, native_platform

HOST_SOURCE = "host/cosim_host.c"
HOST_CFLAGS = ("-std=c99", "-O2", "-Wall", "-Wextra", "-Wpedantic", "-Werror")
EMULATORS = {"aarch64-linux": ("qemu-aarch64", "Debian's qemu-user and libc6:arm64"),
             "x86_64-windows": ("wine", "Debian's wine")}


def build_host(platform: Platform, source_dir: Path, build_dir: Path) -> Path:
    """The host executable for ``platform``, compiled if its source or compiler changed."""
    output = Path(build_dir) / "host" / platform.name / ("cosim_host.exe" if platform.system == "windows"
                                                          else "cosim_host")
    libs = [] if platform.system == "windows" else ["-ldl", "-lm"] if platform == native_platform() else ["-lm"]
    return compile_one_file(Path(source_dir) / HOST_SOURCE, output, platform, HOST_CFLAGS, libs, "the C host")


def compile_one_file(source: Path, output: Path, platform: Platform, cflags: tuple[str, ...],
                     libs: list[str], what: str) -> Path:
    """Compile one C file into ``output`` for ``platform`` (the machine's C compiler for the native
    platform, zig for the others) unless its source, flags and compiler are those of the last
    build (a ``.input-hash`` file beside the output)."""
    from cosim.fmubuild.build import _fmi_header_dir, find_compiler

    if not source.is_file():
        raise FMUBuildError(f"{source} not found: pass the fmus/ source folder")
    if platform == native_platform():
        compiler = [find_compiler()[0], *cflags]
        identity = find_compiler()[1]
    else:
        from cosim.fmubuild.cross import zig_command, zig_version

        compiler = [c for c in zig_command(platform, cflags, output) if not c.startswith("-Wl,-install_name")]
        identity = f"zig {zig_version()}"
    digest = hashlib.sha256(source.read_bytes() + repr((compiler[1:], identity, libs)).encode()).hexdigest()
    stamp = output.with_name(output.name + ".input-hash")
    if output.is_file() and stamp.is_file() and stamp.read_text().strip() == digest:
        return output
    output.parent.mkdir(parents=True, exist_ok=True)
    command = [*compiler, "-I", str(_fmi_header_dir()), str(source), "-o", str(output), *libs]
    result = subprocess.run(command, capture_output=True, text=True, timeout=600)
    if result.returncode != 0:
        raise FMUBuildError(f"compiling {what} for {platform.name} failed:\n{(result.stderr + result.stdout).strip()}")
    for side in (output.with_suffix(".pdb"), output.with_suffix(".lib")):
        side.unlink(missing_ok=True)
    stamp.write_text(digest + "\n")
    return output


def host_command(platform: Platform, executable: Path) -> list[str]:
    """The command that runs ``executable`` (built for ``platform``) on this machine; FMUBuildError
    naming the package when the emulator it needs is not installed."""
    native = native_platform()
    if platform == native:
        return [str(executable)]
    emulator = EMULATORS.get(platform.name) if native.name == "x86_64-linux" else None
    if emulator is None:
        raise FMUBuildError(f"cosim cannot run {platform.name} binaries on {native.name}")
    program, package = emulator
    if shutil.which(program) is None:
        raise FMUBuildError(f"running {platform.name} binaries needs {program} ({package})")
    return [program, str(executable)]


def host_environment() -> dict[str, str]:
    """The environment for the host: wine quiet (its debug channels off)."""
    return {**os.environ, "WINEDEBUG": "-all"}
