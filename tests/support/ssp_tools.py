"""Helpers for the SSP tests: export the paper-1 loop once, and rewrite archives to break them."""

from __future__ import annotations

import zipfile
from collections.abc import Callable
from pathlib import Path

from lxml import etree

from cosim.ssp.xml import NS

SSD = "SystemStructure.ssd"


def ns(prefix: str, local: str) -> str:
    return f"{{{NS[prefix]}}}{local}"


def rewrite(source: Path, target: Path, edit_ssd: Callable | None = None,
            drop: tuple[str, ...] = (), replace: dict[str, bytes] | None = None) -> Path:
    """Copy the archive ``source`` to ``target``, editing the SSD (``edit_ssd(root)``), dropping
    entries and replacing entries' bytes."""
    replace = replace or {}
    with zipfile.ZipFile(source) as src, zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as dst:
        for info in src.infolist():
            if info.filename in drop:
                continue
            data = replace.get(info.filename, src.read(info.filename))
            if info.filename == SSD and edit_ssd is not None:
                root = etree.fromstring(data)
                edit_ssd(root)
                data = etree.tostring(root, xml_declaration=True, encoding="utf-8")
            dst.writestr(info.filename, data)
    return target


def find(root, prefix: str, local: str, **attributes):
    """The first element ``prefix:local`` with the given attribute values."""
    for element in root.iter(ns(prefix, local)):
        if all(element.get(k) == v for k, v in attributes.items()):
            return element
    raise LookupError(f"no {prefix}:{local} with {attributes}")
