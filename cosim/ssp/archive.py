"""SSP archives: unpacked safely, once per file and process."""

from __future__ import annotations

import atexit
import shutil
import tempfile
import zipfile
from pathlib import Path

from cosim.errors import ConfigError, Problem
from cosim.participants.fmu_archive import safe_extract

SSD_FILE = "SystemStructure.ssd"

_EXTRACTED: dict[tuple[str, float, int], Path] = {}


def _cleanup(folder: str) -> None:
    shutil.rmtree(folder, ignore_errors=True)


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
        folder = tempfile.mkdtemp(prefix="cosim-ssp-")
        atexit.register(_cleanup, folder)
        _EXTRACTED[key] = safe_extract(ssp, Path(folder), fmu=False)
    return _EXTRACTED[key]
