"""Which suite a folder belongs to: a suite's results (``--out``) and its baseline
(``--save-baseline``) never mix with another suite's.

A suite writes ``suite.json`` into every folder it fills: its name and its file (resolved). A later
``cosim validate`` into that folder, with or without ``--resume``, and a later ``--save-baseline``
into it go on only for the same suite; another suite is refused before anything is written, with
both suites named and the way out (another folder). The same suite is the same file, or, when
the recorded file no longer exists (a checkout that moved, a baseline made on another machine),
a file with the same suite name. A baseline folder written before ``suite.json`` existed is known
by the suite its ``baseline.json`` names; a results folder written before it is taken as the
suite's own.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from cosim.documents.outputs import output_folder, refuse_link, replace_text
from cosim.errors import CosimError

MARK = "suite.json"
FORMAT = 1


class ForeignFolderError(CosimError):
    """A folder that holds another suite's results or baseline."""


@dataclass(frozen=True)
class SuiteIdentity:
    """A suite as a folder records it: ``name`` and ``file`` (the suite file's resolved path)."""

    name: str
    file: str

    @classmethod
    def of(cls, suite) -> SuiteIdentity:
        return cls(str(suite.name), str(Path(suite.file).resolve()))

    def is_same_suite(self, recorded: SuiteIdentity) -> bool:
        """The same file; or the same name when the recorded file is gone (a moved checkout)."""
        if self.file == recorded.file:
            return True
        return self.name == recorded.name and not Path(recorded.file).exists()

    def describe(self) -> str:
        return f"suite '{self.name}' ({self.file})"


def recorded_owner(folder: Path) -> SuiteIdentity | None:
    """The suite ``folder`` records (``suite.json``, else the suite of a ``baseline.json``); None
    for a folder no suite has written. ForeignFolderError for a record that cannot be read."""
    for name, keys in ((MARK, ("suite", "file")), ("baseline.json", ("suite", "suite_file"))):
        path = refuse_link(folder / name)  # a planted link is refused, not read through
        if not path.is_file():
            continue
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
            return SuiteIdentity(str(data[keys[0]]), str(Path(data[keys[1]]).resolve()))
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise ForeignFolderError(f"{path}: cannot tell which suite made {folder} ({type(exc).__name__}: "
                                     f"{exc}); give another folder") from None
    return None


def refuse_foreign(folder: Path | str, suite, what: str, option: str) -> None:
    """ForeignFolderError if ``folder`` holds another suite's ``what`` (results, baseline),
    naming both suites and ``option`` (the flag to change)."""
    folder = Path(folder)
    me, owner = SuiteIdentity.of(suite), recorded_owner(folder)
    if owner is not None and not me.is_same_suite(owner):
        raise ForeignFolderError(f"{folder} holds the {what} of {owner.describe()}, not of {me.describe()}: "
                                 f"the two would mix; give another {option} (or remove {folder} first)")


def claim_folder(folder: Path | str, suite, what: str, option: str) -> None:
    """Record in ``folder`` (made if missing) that it holds ``suite``'s ``what``, after
    :func:`refuse_foreign`."""
    refuse_foreign(folder, suite, what, option)
    folder = output_folder(folder)
    me, path = SuiteIdentity.of(suite), refuse_link(Path(folder) / MARK)
    if recorded_owner(folder) != me or not path.is_file():
        replace_text(path, json.dumps({"format": FORMAT, "suite": me.name, "file": me.file}, indent=1) + "\n")
