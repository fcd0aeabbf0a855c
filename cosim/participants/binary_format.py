"""Whether an FMU's binary is a shared library this process can load, read from its first bytes.

``dlopen`` of a file that is not a library for this machine fails with messages that name the
wrong thing ("invalid ELF header", "wrong ELF class", or, after fmpy changed the working folder,
"No such file or directory" for the results). :func:`load_problem` says what the file is instead:
empty, text, a Windows or macOS binary, an object file or a program, a library for another
processor or word size. The check reads the ELF header only (its identification, type and
machine); a library that passes it may still fail to load (a missing dependency), and that
error is reported as the loader gives it.
"""

from __future__ import annotations

import platform
import struct
import sys

HEADER_BYTES = 64  # what load_problem reads

_ELF_MACHINES = {3: "x86 (32-bit)", 8: "MIPS", 20: "PowerPC", 21: "PowerPC 64", 40: "ARM (32-bit)", 62: "x86_64",
                 183: "aarch64", 243: "RISC-V"}
_ELF_TYPES = {1: "an object file (.o), not a shared library", 2: "a program (an executable), not a shared library",
              4: "a core dump"}
_THIS_MACHINE = {"x86_64": 62, "amd64": 62, "aarch64": 183, "arm64": 183, "i386": 3, "i686": 3}


def describe(header: bytes) -> str:
    """What a file is, by its first bytes: ``"an ELF shared library for x86_64"``, ``"empty"``, ..."""
    if not header:
        return "an empty file"
    if header.startswith(b"\x7fELF"):
        machine, kind = _elf_machine(header), _ELF_TYPES.get(_elf_type(header), "an ELF shared library")
        return f"{kind} for {machine}" if kind.startswith("an ELF") else f"{kind} (ELF, {machine})"
    if header.startswith(b"MZ"):
        return "a Windows binary (PE)"
    if header[:4] in (b"\xcf\xfa\xed\xfe", b"\xce\xfa\xed\xfe", b"\xca\xfe\xba\xbe", b"\xfe\xed\xfa\xcf"):
        return "a macOS binary (Mach-O)"
    if header.startswith(b"#!"):
        return "a script"
    try:
        header.decode("utf-8")
        return "a text file"
    except UnicodeDecodeError:
        return "not a binary of any known format"


def load_problem(header: bytes, folder: str) -> str | None:
    """Why the file that starts with ``header`` cannot be loaded from ``binaries/<folder>/`` on
    this machine (Linux: an ELF shared library of this processor and word size), or None."""
    if not sys.platform.startswith("linux"):
        return None  # other systems: the loader's own message
    what = describe(header)
    if not header.startswith(b"\x7fELF"):
        return f"is not a shared library for {folder}: it is {what}"
    if len(header) < 20 or header[5] not in (1, 2):
        return f"is not a shared library for {folder}: its ELF header is cut short or damaged"
    if _elf_type(header) != 3:
        return f"is not a shared library for {folder}: it is {what}"
    bits = {1: 32, 2: 64}.get(header[4])
    machine = _THIS_MACHINE.get(platform.machine().lower())
    if machine is not None and _elf_number(header, 18) != machine:
        return f"was built for {_elf_machine(header)}, not for this machine ({_ELF_MACHINES[machine]})"
    ours = struct.calcsize("P") * 8
    if bits is not None and bits != ours:
        return f"is a {bits}-bit library; this Python is {ours}-bit"
    return None


def _elf_number(header: bytes, offset: int) -> int:
    order = "<" if header[5] == 1 else ">"
    return struct.unpack_from(f"{order}H", header, offset)[0]


def _elf_type(header: bytes) -> int:
    return _elf_number(header, 16) if len(header) >= 20 and header[5] in (1, 2) else 0


def _elf_machine(header: bytes) -> str:
    if len(header) < 20 or header[5] not in (1, 2):
        return "an unknown processor"
    number = _elf_number(header, 18)
    return _ELF_MACHINES.get(number, f"ELF machine {number}")
