"""``cosim examples DIR``: the example run files, suites and comparisons, ready to run anywhere.

Copies every file of cosim's ``scenarios/`` (run files, suites, comparisons, the road table) into
``DIR`` and rewrites each FMU path into cosim's plants (``../fmus/build/NAME.fmu``) to the
built-in name (``builtin:NAME``, :mod:`cosim.fmubuild.builtin`), so that
``cosim run DIR/demo_pi_speed.yaml`` works right after ``pip install``, from any folder, and
builds (or takes the prebuilt) FMUs on first use. Comments that say ``cosim run scenarios/...``
are rewritten to ``DIR``. Files already in ``DIR`` are kept unless ``force``. Nothing is
written outside ``DIR``: a symbolic link in ``DIR`` at the name of an example (dangling, to a
file or to a folder elsewhere) is refused before any file is written, with or without ``force``
(:mod:`cosim.documents.outputs`).
"""

from __future__ import annotations

import re
from pathlib import Path

from cosim import resources
from cosim.documents.outputs import output_folder, refuse_link, write_bytes, write_text
from cosim.errors import CosimError

_FMU_PATH = re.compile(r"""(?P<quote>["']?)(?:\.\./)?fmus/build/(?P<name>[A-Za-z_][A-Za-z0-9_]*(?:-fmi3)?)\.fmu(?P=quote)""")
_COPIED = ("*.yaml", "*.csv", "*.md")


class ExamplesError(CosimError):
    """The examples cannot be written (DIR is a file, or a file would be overwritten)."""


def rewritten(text: str, folder_name: str) -> str:
    """A scenario file's text with built-in FMU names for the plant paths, commands naming ``folder_name``."""
    text = _FMU_PATH.sub(lambda m: f'"builtin:{m.group("name")}"', text)
    return re.sub(r"(?<![\w./-])scenarios/", f"{folder_name}/", text)


def write_examples(folder: Path | str, force: bool = False) -> list[Path]:
    """Copy the examples into ``folder`` (created); returns the files written."""
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise ExamplesError(f"{folder} exists and is not a folder")
    source = resources.data_dir("scenarios")
    files = sorted({p for pattern in _COPIED for p in source.glob(pattern)})
    for path in files:  # a link at an example's name would write outside DIR: refused, force or not
        refuse_link(folder / path.name)
    existing = [folder / p.name for p in files if (folder / p.name).exists()]
    if existing and not force:
        raise ExamplesError(f"{len(existing)} of the files exist in {folder} (e.g. {existing[0].name}); "
                            f"pass --force to overwrite them")
    output_folder(folder)
    written = []
    for path in files:
        target = folder / path.name
        if path.suffix == ".yaml":
            write_text(target, rewritten(path.read_text(encoding="utf-8"), str(folder).rstrip("/") or "."))
        else:
            write_bytes(target, path.read_bytes())
        written.append(target)
    return written
