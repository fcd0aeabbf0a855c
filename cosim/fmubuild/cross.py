"""Cross-compilation with zig, and universal (fat) Mach-O files for FMI 2's ``darwin64``.

zig's C compiler (``python -m ziglang cc``, from the ``ziglang`` wheel on PyPI) carries the headers
and link stubs of glibc, the Windows UCRT (MinGW-w64) and macOS, so one Linux machine builds the
binaries of every platform in :mod:`cosim.fmubuild.platforms` without an SDK. The glibc version is
pinned in the target (2.17), so the Linux binaries load on any distribution since 2014.
"""

from __future__ import annotations

import struct
import subprocess
import sys
from functools import lru_cache
from pathlib import Path

from cosim.errors import FMUBuildError
from cosim.fmubuild.platforms import Platform

# Flags beside the build's own CFLAGS: no debug information (zig adds it otherwise); no warning
# for the FMI 3 header's "()" callback declarations, which zig's clang treats as an error under
# -Werror (-Wstrict-prototypes); no fused multiply-add where the source has a multiply and an add
# (clang contracts them on aarch64 by default; gcc on x86_64 does not), so the platforms differ
# only by their C libraries' transcendental functions. A macOS library also names itself by
# @rpath, not the build folder (zig_command).
ZIG_FLAGS = ("-g0", "-Wno-strict-prototypes", "-ffp-contract=off")


@lru_cache(maxsize=None)
def zig_version() -> str:
    """The version of the ziglang package's zig, or FMUBuildError when it is not installed."""
    try:
        import ziglang  # noqa: F401
    except ImportError:
        raise FMUBuildError("cross-compiling needs zig: pip install ziglang (or cosim-fmu[cross]); "
                            "'--platforms native' builds for this machine only") from None
    out = subprocess.run([sys.executable, "-m", "ziglang", "version"], capture_output=True, text=True, timeout=120)
    if out.returncode != 0:
        raise FMUBuildError(f"zig does not run: {out.stderr.strip() or out.stdout.strip()}")
    return out.stdout.strip()


def zig_command(target: Platform, cflags: tuple[str, ...], output: Path) -> list[str]:
    """The compiler command up to the sources: ``python -m ziglang cc -target ... <flags>``."""
    flags = [f for f in cflags if not (target.system == "windows" and f == "-fPIC")]
    extra = [f"-Wl,-install_name,@rpath/{output.name}"] if target.system == "darwin" else []
    return [sys.executable, "-m", "ziglang", "cc", "-target", target.zig_target, *flags, *ZIG_FLAGS, *extra]


def clean_side_files(output: Path) -> None:
    """zig writes a .pdb and an import .lib beside a Windows DLL: not part of an FMU."""
    for suffix in (".pdb", ".lib"):
        output.with_suffix(suffix).unlink(missing_ok=True)
    output.with_name(output.stem + ".lib").unlink(missing_ok=True)


_FAT_MAGIC = 0xCAFEBABE
_MH_MAGIC_64 = 0xFEEDFACF
_ALIGN = 14  # 16 KiB, the page size of arm64 macOS (and a multiple of x86_64's 4 KiB)


def fat_macho(slices: list[bytes]) -> bytes:
    """One universal Mach-O file holding the thin 64-bit Mach-O ``slices`` (what ``lipo -create``
    writes): a big-endian ``fat_header`` and one ``fat_arch`` per slice, each slice at an offset
    aligned to 2^14 bytes."""
    header = struct.pack(">II", _FAT_MAGIC, len(slices))
    offset = len(header) + 20 * len(slices)
    entries, body = [], b""
    for data in slices:
        magic, cputype, cpusubtype = struct.unpack_from("<III", data)
        if magic != _MH_MAGIC_64:
            raise FMUBuildError(f"not a thin 64-bit Mach-O file (magic {magic:#x})")
        start = -(-(offset + len(body)) // (1 << _ALIGN)) * (1 << _ALIGN)
        body += b"\0" * (start - offset - len(body)) + data
        entries.append(struct.pack(">IIIII", cputype, cpusubtype, start, len(data), _ALIGN))
    return header + b"".join(entries) + body
