"""Where an SSD comes from: an SSP archive (unpacked safely, once per file and process), an unpacked
folder, or a bare ``.ssd`` file."""

from __future__ import annotations

import zipfile
from pathlib import Path

from cosim.documents import scratch
from cosim.errors import ConfigError, Problem
from cosim.participants.fmu_archive import safe_extract

SSD_FILE = "SystemStructure.ssd"

_EXTRACTED: dict[tuple[str, float, int], Path] = {}


def extract(ssp: Path) -> Path:
    """Unpack ``ssp`` safely into a temporary folder (kept until the process ends; cached)."""
    if not ssp.exists():
        raise ConfigError([Problem(str(ssp), None, "", "SSP file not found")])
    if not zipfile.is_zipfile(ssp):
        raise ConfigError([Problem(str(ssp), None, "", "not an SSP archive (not a zip file)")])
    with zipfile.ZipFile(ssp) as archive:
        if SSD_FILE not in archive.namelist():
            raise ConfigError([Problem(str(ssp), None, "", f"not an SSP archive: no {SSD_FILE} at its top "
                                                           f"(entries: {', '.join(archive.namelist()[:8])})")])
    stat = ssp.stat()
    key = (str(ssp.resolve()), stat.st_mtime, stat.st_size)
    if key not in _EXTRACTED or not _EXTRACTED[key].exists():
        folder = scratch.temporary_folder("cosim-ssp-")  # removed when the process ends, however it ends
        _EXTRACTED[key] = safe_extract(ssp, Path(folder), fmu=False)
    return _EXTRACTED[key]


def is_ssp_input(path) -> bool:
    """An .ssp archive, a bare .ssd, or a folder holding a SystemStructure.ssd."""
    path = Path(path)
    return path.suffix.lower() in (".ssp", ".ssd") or (path.is_dir() and (path / SSD_FILE).is_file())


def open_source(path: Path) -> tuple[Path, Path, Path | None, str]:
    """``(root folder, SSD file, confinement, label)`` of an SSP input.

    An archive is unpacked and its sources must stay inside it (``confinement`` is the folder); an
    unpacked folder or a bare ``.ssd`` may refer to FMUs next to it, in sibling folders
    (``confinement`` None), as a user's own files do. ``label`` names the SSD in messages.
    """
    path = Path(path)
    if path.is_dir():
        ssd = path / SSD_FILE
        if not ssd.is_file():
            raise ConfigError([Problem(str(path), None, "", f"no {SSD_FILE} in this folder")])
        return path, ssd, None, str(ssd)
    if path.suffix.lower() == ".ssd":
        if not path.is_file():
            raise ConfigError([Problem(str(path), None, "", "SSD file not found")])
        return path.parent, path, None, str(path)
    root = extract(path)
    return root, root / SSD_FILE, root, f"{path}!{SSD_FILE}"
