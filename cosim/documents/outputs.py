"""Files cosim writes into a folder the user gave, and nowhere else.

A results folder (``cosim run --out``, ``validate --out``, a baseline, ``cosim examples DIR``)
may hold a symbolic link planted where cosim writes: ``OUT/.cosim.lock -> ~/.bashrc``, a
dangling ``OUT/results.csv -> /tmp/elsewhere``, ``OUT/runs -> /``. Opening such a name with
``open(path, "w")`` writes through the link: it truncates the target or creates a file outside
the folder. Every writer in cosim therefore goes through this module:

* :func:`open_new` creates or truncates a file with ``O_NOFOLLOW`` (a link at the name is
  refused, never followed) and accepts only a regular file there (a named pipe would block);
* :func:`replacing` writes a temporary file (``NAME.tmp``, opened the same way) and renames it
  over ``NAME``, refusing a link at either name;
* :func:`output_folder` creates the folder the user gave (which may be a link: the user chose it),
  :func:`make_folder` a folder inside it, refusing a link at it or at any folder between;
* :func:`save_figure` saves a matplotlib figure through :func:`open_new`.

The refusal is one :class:`~cosim.errors.LinkedOutputError` naming the file and the link's
target. The output folder itself may be a link (the user chose it); only names *inside* it are
held to this. The checks of the folders between are made with ``lstat`` before the file is
opened: a link swapped in by a concurrent process between the check and the open is not caught
(the file's own name is, by the kernel).
"""

from __future__ import annotations

import contextlib
import os
import stat
from collections.abc import Iterator
from pathlib import Path
from typing import IO

from cosim.errors import LinkedOutputError, ResultsWriteError

_NOFOLLOW = getattr(os, "O_NOFOLLOW", 0)
_NONBLOCK = getattr(os, "O_NONBLOCK", 0)  # a named pipe without a reader fails at once instead of blocking
_CLOEXEC = getattr(os, "O_CLOEXEC", 0)
_NOT_REGULAR = "it is not a regular file (a pipe, socket or device); remove it or choose another name"


def _link_target(path: Path) -> str:
    try:
        return os.readlink(path)
    except OSError:
        return "?"


def refuse_link(path: Path | str) -> Path:
    """``path`` if nothing is there or it is not a symbolic link; LinkedOutputError otherwise."""
    path = Path(path)
    if path.is_symlink():
        raise LinkedOutputError(path, _link_target(path))
    return path


def output_folder(path: Path | str) -> Path:
    """Create the output folder the user gave (with its parents) if missing and return it; it may
    be a link to a folder (the user chose it). ResultsWriteError if it is a file or cannot be made."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ResultsWriteError(path, NotADirectoryError(0, "it is a file, not a folder"))
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ResultsWriteError(path, exc) from None
    return path


def make_folder(path: Path | str, inside: Path | str) -> Path:
    """Create folder ``path`` inside the output folder ``inside`` (see :func:`output_folder`) and
    return it: every folder below ``inside`` down to ``path`` must be a real folder, not a link
    (LinkedOutputError) nor a file (ResultsWriteError)."""
    path, inside = Path(path), output_folder(inside)
    relative = path.relative_to(inside)
    for depth in range(1, len(relative.parts) + 1):
        folder = inside.joinpath(*relative.parts[:depth])
        refuse_link(folder)
        try:
            folder.mkdir(exist_ok=True)
        except FileExistsError:
            raise ResultsWriteError(folder, NotADirectoryError(0, "it is a file, not a folder")) from None
        except OSError as exc:
            raise ResultsWriteError(folder, exc) from None
        if not folder.is_dir():
            raise ResultsWriteError(folder, NotADirectoryError(0, "it is a file, not a folder"))
    return path


def open_descriptor(path: Path | str, read: bool = False, truncate: bool = True) -> int:
    """A file descriptor of ``path`` opened for writing (and reading when ``read``), the file
    created if missing and truncated when ``truncate``, never through a symbolic link.
    LinkedOutputError for a link at ``path``, ResultsWriteError for a folder or anything else that
    is not a regular file there."""
    path = Path(path)
    flags = (os.O_RDWR if read else os.O_WRONLY) | os.O_CREAT | _NOFOLLOW | _NONBLOCK | _CLOEXEC
    flags |= getattr(os, "O_BINARY", 0)  # truncated only once it is known to be ours alone
    if not _NOFOLLOW:  # pragma: no cover - Windows: no O_NOFOLLOW, check before
        refuse_link(path)
    try:
        fd = os.open(path, flags, 0o666)
    except OSError as exc:
        raise _open_error(path, exc) from None
    try:
        _regular_file(path, fd)
        if truncate:
            os.ftruncate(fd, 0)
    except BaseException:
        os.close(fd)
        raise
    return fd


def open_new(path: Path | str, mode: str = "w", newline: str | None = None) -> IO:
    """Open ``path`` for writing as :func:`open_descriptor` does (created or truncated; text in
    UTF-8); ``mode`` is "w" or "wb"."""
    fd = open_descriptor(path)
    if "b" in mode:
        return os.fdopen(fd, "wb")
    return os.fdopen(fd, "w", encoding="utf-8", newline=newline)


def _open_error(path: Path, exc: OSError) -> ResultsWriteError:
    if path.is_symlink():  # ELOOP: O_NOFOLLOW met a link (dangling or not)
        return LinkedOutputError(path, _link_target(path))
    if path.is_dir():
        return ResultsWriteError(path, IsADirectoryError(0, "it is a folder, not a file; remove it or choose "
                                                            "another name"))
    if path.exists() and not path.is_file():  # ENXIO: a named pipe without a reader
        return ResultsWriteError(path, OSError(0, _NOT_REGULAR))
    return ResultsWriteError(path, exc)


def _regular_file(path: Path, fd: int) -> None:
    """Refuse what is not a regular file (a named pipe, a device) and a file that has other names
    (a hard link: writing it would change the file under its other name, e.g. in a snapshot made
    with ``cp -al``); clear O_NONBLOCK again."""
    status = os.fstat(fd)
    if not stat.S_ISREG(status.st_mode):
        raise ResultsWriteError(path, OSError(0, _NOT_REGULAR))
    if status.st_nlink > 1:
        raise ResultsWriteError(path, OSError(0, f"it is one of {status.st_nlink} names of one file (a hard link); "
                                                 f"cosim writes nothing another name shares: remove it or choose "
                                                 f"another folder"))
    if _NONBLOCK:
        import fcntl

        fcntl.fcntl(fd, fcntl.F_SETFL, fcntl.fcntl(fd, fcntl.F_GETFL) & ~_NONBLOCK)


def write_text(path: Path | str, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` as :func:`open_new` opens it."""
    with open_new(path, "w") as stream:
        stream.write(text)
    return Path(path)


def write_bytes(path: Path | str, data: bytes) -> Path:
    """Write ``data`` to ``path`` as :func:`open_new` opens it."""
    with open_new(path, "wb") as stream:
        stream.write(data)
    return Path(path)


def temporary_name(path: Path | str) -> Path:
    """``NAME.tmp`` beside ``path``: where :func:`replacing` writes before the rename."""
    path = Path(path)
    return path.with_name(path.name + ".tmp")


@contextlib.contextmanager
def replacing(path: Path | str, mode: str = "w", newline: str | None = None,
              temporary: Path | str | None = None) -> Iterator[IO]:
    """Write ``path`` whole or not at all: the stream goes to ``temporary`` (default ``NAME.tmp``,
    opened by :func:`open_new`), which is renamed over ``path`` when the block ends without error,
    and removed when it fails. A link at either name is refused; OSError becomes ResultsWriteError."""
    path = refuse_link(path)
    tmp = Path(temporary) if temporary is not None else temporary_name(path)
    stream = open_new(tmp, mode, newline=newline)
    try:
        with stream:
            yield stream
        os.replace(tmp, path)
    except BaseException as exc:
        _remove_own(tmp)
        if isinstance(exc, OSError):
            raise ResultsWriteError(path, exc) from None
        raise


def _remove_own(tmp: Path) -> None:
    """Remove the temporary file this module made (a link put there since is left alone)."""
    with contextlib.suppress(OSError):
        if not tmp.is_symlink():
            tmp.unlink()


def replace_text(path: Path | str, text: str) -> Path:
    """Write ``text`` to ``path`` through :func:`replacing` (never torn, no .tmp left)."""
    with replacing(path) as stream:
        stream.write(text)
    return Path(path)


def replace_bytes(path: Path | str, data: bytes, temporary: Path | str | None = None) -> Path:
    """Write ``data`` to ``path`` through :func:`replacing`."""
    with replacing(path, "wb", temporary=temporary) as stream:
        stream.write(data)
    return Path(path)


def check_output_file(path: Path | str, temporary: Path | str | None = None) -> Path:
    """The file a command was asked to write (``x.fmu``, ``x.ssp``), checked before anything is
    built, creating nothing: it is not a folder, a link or another kind of file, nor is
    ``temporary`` (the name it is written under first), and its parent is a writable folder or can
    be made (no file on the way). ResultsWriteError (LinkedOutputError) naming what is wrong."""
    path = Path(path)
    _check_file_name(path, "give the name of the file to write")
    if temporary is not None:
        _check_file_name(Path(temporary), f"cosim writes {path.name} there first, then renames it: remove it")
    folder = path.parent
    while not folder.exists() and not folder.is_symlink() and folder != folder.parent:
        folder = folder.parent  # the first existing folder on the way: the rest is made when writing
    if not folder.is_dir():
        raise ResultsWriteError(folder, NotADirectoryError(0, f"it is not a folder, so {path} cannot be written"))
    if not os.access(folder, os.W_OK | os.X_OK):
        raise ResultsWriteError(path, PermissionError(0, f"the folder {folder} is not writable"))
    return path


def _check_file_name(path: Path, advice: str) -> None:
    if path.is_symlink():
        raise LinkedOutputError(path, _link_target(path), f"cosim does not write through it: {advice}")
    if path.is_dir():
        raise ResultsWriteError(path, IsADirectoryError(0, f"it is a folder, not a file; {advice}"))
    if path.exists() and not path.is_file():
        raise ResultsWriteError(path, OSError(0, _NOT_REGULAR))


def save_figure(fig, path: Path | str, dpi: int = 110) -> Path:
    """Save the matplotlib figure ``fig`` to ``path`` (its suffix names the format, PNG by
    default) as :func:`open_new` opens it."""
    path = Path(path)
    with open_new(path, "wb") as stream:
        fig.savefig(stream, format=path.suffix.lstrip(".").lower() or "png", dpi=dpi)
    return path
