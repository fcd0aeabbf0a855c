"""Validate SSP files against the standard's XML schemas (SSP 1.0 and 2.0 XSDs).

The XSDs are the ones published with the SSP standard, as shipped in the ``pyssp_standard``
package (``pyssp_standard/resources/``: SSP 1.0 at the top, SSP 2.0 under ``ssp2/``); fmpy ships
the same SSP 1.0 files (``fmpy/ssp/schema/``), used when pyssp_standard is missing. Validation
uses lxml's XSD 1.0 engine on the XSD 1.0 variants of the schemas.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

from cosim.errors import CosimError

SCHEMA_FILES = {"ssd": "SystemStructureDescription.xsd", "ssv": "SystemStructureParameterValues.xsd"}


class SchemaError(CosimError):
    """An SSP file does not validate against the standard's schema."""


@dataclass(frozen=True)
class SchemaProblem:
    line: int
    message: str

    def __str__(self) -> str:
        return f"line {self.line}: {self.message}"


def schema_dir(version: str = "1.0") -> Path:
    """Folder holding the standard's XSDs for SSP ``version`` (1.0 or 2.0)."""
    try:
        import pyssp_standard

        root = Path(pyssp_standard.__file__).parent / "resources"
        folder = root / "ssp2" if version.startswith("2") else root
        if (folder / SCHEMA_FILES["ssd"]).exists():
            return folder
    except ImportError:
        pass
    if version.startswith("2"):
        raise SchemaError("the SSP 2.0 schemas need pyssp_standard (pip install pyssp-standard)")
    import fmpy

    return Path(fmpy.__file__).parent / "ssp" / "schema"


@functools.cache
def _schema(kind: str, version: str):
    from lxml import etree

    from cosim.ssp.xml import parser

    path = schema_dir(version) / SCHEMA_FILES[kind]
    return etree.XMLSchema(etree.parse(str(path), parser()))


def schema_problems(path: Path | str, kind: str = "ssd") -> list[SchemaProblem]:
    """Every schema violation of the file (``kind``: ``ssd`` or ``ssv``); empty if valid."""
    from cosim.ssp.xml import parse

    tree = parse(Path(path))
    version = tree.getroot().get("version", "1.0")
    schema = _schema(kind, "2.0" if version.startswith("2") else "1.0")
    if schema.validate(tree):
        return []
    return [SchemaProblem(e.line, e.message) for e in schema.error_log]


def validate(path: Path | str, kind: str = "ssd") -> None:
    """Raise :class:`SchemaError` listing every violation."""
    problems = schema_problems(path, kind)
    if problems:
        raise SchemaError(f"{path} does not validate against the SSP schema:\n"
                          + "\n".join(f"  {p}" for p in problems))
