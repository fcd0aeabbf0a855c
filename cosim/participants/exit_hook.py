"""An FMU binary's calls of ``exit()``, redirected so that they never look like success.

An FMU that calls ``exit(0)`` (or ``_exit``, ``_Exit``, ``quick_exit``) inside an FMI function
ends the process with status 0: a CI job would see a passed run whose results stop half-way. On
Linux, after fmpy has loaded an FMU's shared library, :func:`redirect_exits` rewrites the
library's own bindings of those functions, the slots its relocations fill (``R_*_JUMP_SLOT`` of
the PLT, ``R_*_GLOB_DAT`` and absolute pointers of the GOT), to point at small C functions of the
compiled loop library (``cosim_exit_redirect``). In cosim's own process they call back into
Python, which names the FMI call in progress and hands over to
:func:`cosim.master.exits.participant_exited`: it keeps the rows, writes run.json ``crashed`` and
ends the process with exit code 1. In a child process the FMU forked they do what the FMU asked,
in C (the child's exit status is the FMU's business, and Python could deadlock there). Without
that library the slots point at ctypes callbacks, which cannot tell a forked child.

The library's dynamic section, relocation and symbol tables are read in memory through the
link map ``dlinfo`` gives; a slot in a read-only page (RELRO) is made writable for the store and
protected again. Nothing else in the process changes: cosim's own ``exit`` and every other
library's stay as they are.

Not caught (``cosim run --isolate`` reports these from outside the process): an exit made by a
library the FMU itself loads (it binds its own slots), through ``dlsym``, by a raw system call,
or from Python code inside a PythonFMU; and every platform but 64-bit Linux on x86_64 / aarch64.
"""

from __future__ import annotations

import ctypes
import mmap
import platform
import sys
from functools import lru_cache

import numpy as np

from cosim.master.calls import callback
from cosim.master.exits import participant_exited

EXIT_FUNCTIONS = frozenset({b"exit", b"_exit", b"_Exit", b"quick_exit"})

# Relocations that store a symbol's address in a slot: R_X86_64_64 / GLOB_DAT / JUMP_SLOT and
# R_AARCH64_ABS64 / GLOB_DAT / JUMP_SLOT.
_ADDRESS_RELOCATIONS = {"x86_64": (1, 6, 7), "aarch64": (257, 1025, 1026)}
_DT_PLTRELSZ, _DT_STRTAB, _DT_SYMTAB, _DT_RELA, _DT_RELASZ, _DT_JMPREL = 2, 5, 6, 7, 8, 23
_RTLD_DI_LINKMAP = 2
_PROT = {"r": 1, "w": 2, "x": 4}

_EXIT_TYPE = ctypes.CFUNCTYPE(None, ctypes.c_int)
_callbacks: list = []  # alive for the process' life: a redirected slot points at one of them

_RELA = np.dtype([("offset", "<u8"), ("info", "<u8"), ("addend", "<i8")])
_SYM = np.dtype([("name", "<u4"), ("info", "u1"), ("other", "u1"), ("shndx", "<u2"), ("value", "<u8"),
                 ("size", "<u8")])


class _LinkMap(ctypes.Structure):
    _fields_ = [("l_addr", ctypes.c_size_t), ("l_name", ctypes.c_char_p), ("l_ld", ctypes.c_void_p),
                ("l_next", ctypes.c_void_p), ("l_prev", ctypes.c_void_p)]


class _Dyn(ctypes.Structure):
    _fields_ = [("d_tag", ctypes.c_int64), ("d_val", ctypes.c_uint64)]


@lru_cache(maxsize=1)
def _libc():
    """libc with ``dlinfo`` and ``mprotect``, or None where this module cannot work."""
    machine = platform.machine().lower()
    if not sys.platform.startswith("linux") or ctypes.sizeof(ctypes.c_void_p) != 8 or \
            machine not in _ADDRESS_RELOCATIONS:
        return None
    libc = ctypes.CDLL(None, use_errno=True)
    dlinfo = getattr(libc, "dlinfo", None)
    if dlinfo is None:  # glibc before 2.34 keeps it in libdl
        try:
            dlinfo = ctypes.CDLL("libdl.so.2").dlinfo
        except (OSError, AttributeError):
            return None
    dlinfo.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_void_p]
    dlinfo.restype = ctypes.c_int
    libc.mprotect.argtypes = [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_int]
    libc.mprotect.restype = ctypes.c_int
    return libc, dlinfo, _ADDRESS_RELOCATIONS[machine]


def redirect_exits(library: ctypes.CDLL) -> int:
    """Point the exit functions that FMU binary ``library`` binds at cosim's handler; the number
    of slots redirected (0 where this is not supported, see the module docstring). The handler
    names the participant and call from the call in progress (:mod:`cosim.master.calls`)."""
    found = _libc()
    handle = getattr(library, "_handle", None)
    if found is None or not handle:
        return 0
    libc, dlinfo, relocation_types = found
    link_map = ctypes.POINTER(_LinkMap)()
    if dlinfo(handle, _RTLD_DI_LINKMAP, ctypes.byref(link_map)) != 0 or not link_map:
        return 0
    slots = _exit_slots(link_map.contents, relocation_types)
    targets = _targets() if slots else {}
    return sum(_store(libc, slot, targets[name]) for slot, name in slots)


def _dynamic(link_map: _LinkMap) -> dict[int, int]:
    """The dynamic section's entries, table addresses absolute (glibc relocates them in place on
    most platforms; an entry still below the load address is an offset from it)."""
    entries, address = {}, link_map.l_ld
    while True:
        entry = _Dyn.from_address(address)
        if entry.d_tag == 0:
            return entries
        entries.setdefault(entry.d_tag, entry.d_val)
        address += ctypes.sizeof(_Dyn)


def _exit_slots(link_map: _LinkMap, relocation_types: tuple[int, ...]) -> list[tuple[int, bytes]]:
    """``(slot address, function name)`` of every relocation binding an exit function."""
    base = link_map.l_addr
    dynamic = _dynamic(link_map)

    def absolute(tag: int) -> int | None:
        value = dynamic.get(tag)
        return None if not value else (value if value >= base else value + base)

    strtab, symtab = absolute(_DT_STRTAB), absolute(_DT_SYMTAB)
    if strtab is None or symtab is None:
        return []
    slots = []
    for table, size in ((_DT_JMPREL, _DT_PLTRELSZ), (_DT_RELA, _DT_RELASZ)):
        start, length = absolute(table), dynamic.get(size, 0)
        if start is None or length < _RELA.itemsize:
            continue
        relocations = np.frombuffer(ctypes.string_at(start, length - length % _RELA.itemsize), dtype=_RELA)
        kinds, symbols = relocations["info"] & 0xFFFFFFFF, relocations["info"] >> np.uint64(32)
        for relocation, symbol in zip(relocations[np.isin(kinds, relocation_types) & (symbols > 0)],
                                      symbols[np.isin(kinds, relocation_types) & (symbols > 0)]):
            entry = np.frombuffer(ctypes.string_at(symtab + int(symbol) * _SYM.itemsize, _SYM.itemsize), _SYM)[0]
            name = ctypes.string_at(strtab + int(entry["name"]))
            if name in EXIT_FUNCTIONS:
                slots.append((base + int(relocation["offset"]), name))
    return slots


def _protection(address: int) -> int | None:
    """The protection of the mapping that holds ``address`` (from /proc/self/maps)."""
    with open("/proc/self/maps") as maps:
        for line in maps:
            span, perms = line.split()[:2]
            low, high = (int(x, 16) for x in span.split("-"))
            if low <= address < high:
                return sum(_PROT.get(c, 0) for c in perms[:3])
    return None


def _store(libc, slot: int, target: int) -> bool:
    """Store the address ``target`` in the pointer slot, through a read-only page if need be
    (protected again as it was); False, and the slot left as it is, where that cannot be done."""
    page_size = mmap.PAGESIZE
    page = slot & ~(page_size - 1)
    protection = _protection(slot)
    if protection is None:
        return False  # not in a mapping of this process: never touched
    writable = protection & _PROT["w"]
    if not writable and libc.mprotect(page, page_size, _PROT["r"] | _PROT["w"]) != 0:
        return False  # the FMU's exit then ends the process (cosim run --isolate reports it)
    ctypes.c_void_p.from_address(slot).value = target
    if not writable:
        libc.mprotect(page, page_size, protection)
    return True


# The kind codes of cosim_exit_redirect (fmus/loop/cosim_loop.c), in order.
_KINDS = (b"exit", b"_exit", b"_Exit", b"quick_exit")
_HANDLER_TYPE = ctypes.CFUNCTYPE(None, ctypes.c_int, ctypes.c_int)


@callback
def _exited(kind: int, status: int) -> None:
    """An FMU called exit function ``kind`` with ``status`` (in cosim's own process)."""
    participant_exited(_KINDS[kind].decode(), status, None, _fmi_function(sys._getframe()))


@lru_cache(maxsize=1)
def _targets() -> dict[bytes, int]:
    """Where an FMU's exit bindings are pointed: the compiled loop library's C functions, which
    hand the call to :func:`_exited` in this process and do what the FMU asked in a child it
    forked (no Python there, where the GIL may be held by a thread the child does not have); else,
    without that library, ctypes callbacks straight to :func:`_exited`."""
    from cosim.master.compiled import load_library

    handler = _HANDLER_TYPE(_exited)
    _callbacks.append(handler)
    library, _ = load_library()
    if library is not None and hasattr(library, "cosim_exit_redirect"):
        library.cosim_exit_redirect.restype = ctypes.c_void_p
        library.cosim_exit_redirect.argtypes = [ctypes.c_int]
        library.cosim_exit_handler.argtypes = [_HANDLER_TYPE]
        library.cosim_exit_handler(handler)  # this process' pid: its exits reach the handler
        import os

        os.register_at_fork(after_in_child=lambda: library.cosim_exit_handler(handler))  # a Python fork is cosim's
        return {name: library.cosim_exit_redirect(kind) for kind, name in enumerate(_KINDS)}
    targets = {}
    for kind, name in enumerate(_KINDS):
        function = _EXIT_TYPE(lambda status, kind=kind: _exited(kind, status))
        _callbacks.append(function)
        targets[name] = ctypes.cast(function, ctypes.c_void_p).value
    return targets


def _fmi_function(frame) -> str | None:
    """The FMI function fmpy is calling (its ``_call(fname, ...)`` frame), or None (the compiled
    loop calls FMUs from C: the run's labelled call names it then)."""
    while frame is not None:
        if frame.f_code.co_name == "_call" and "fname" in frame.f_locals:
            return str(frame.f_locals["fname"])
        frame = frame.f_back
    return None
