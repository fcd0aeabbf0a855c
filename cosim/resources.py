"""Where cosim's own files are: in the installed package (a wheel) or in a checkout.

A wheel carries the FMU sources (``fmus/``: the C framework, the plants, the conformance zoo, the
stepping loop, the C host, the native controllers), the example scenarios and road files, the
Modelica twins and the licence as package data under ``cosim/_data/`` (pyproject.toml maps the
checkout's top-level folders there). A checkout (``pip install -e .``) has them at the top level
beside ``cosim/``, and has no ``cosim/_data``: that is how the two are told apart.

Built FMUs go to ``fmus/build/`` in a checkout (as always) and, when installed, to the user's
cache folder (``platformdirs.user_cache_path("cosim")``, one folder per cosim version), or to
``$COSIM_CACHE/fmus`` when that is set. A release wheel also carries *prebuilt* plant FMUs and stepping
loops for every platform (``fmus/prebuilt/``, made by ``cosim build-fmus --prebuilt``), so that a
user without a C compiler gets working FMUs.
"""

from __future__ import annotations

import os
from pathlib import Path

DISTRIBUTION = "cosim-fmu"  # the name on PyPI (the import package and the command are `cosim`)
CACHE_ENV = "COSIM_CACHE"

_PACKAGE = Path(__file__).resolve().parent
_INSTALLED = _PACKAGE / "_data"


def installed() -> bool:
    """True when cosim runs from an installed wheel (its data under ``cosim/_data``), False in a checkout."""
    return _INSTALLED.is_dir()


def data_dir(name: str) -> Path:
    """The folder ``fmus``, ``scenarios`` or ``modelica`` of this installation."""
    if name not in ("fmus", "scenarios", "modelica"):
        raise ValueError(f"no data folder named {name!r} (fmus, scenarios, modelica)")
    return (_INSTALLED if installed() else _PACKAGE.parent) / name


def license_file() -> Path:
    """cosim's licence (BSD-2-Clause): the checkout's LICENSE, or the copy in the wheel's data."""
    return _INSTALLED / "LICENSE" if installed() else _PACKAGE.parent / "LICENSE"


def build_dir() -> Path:
    """Where ``cosim build-fmus`` and ``fmu: builtin:NAME`` put built FMUs: ``fmus/build/`` of a
    checkout; installed, ``$COSIM_CACHE`` or the user cache folder, per cosim version."""
    if not installed():
        return data_dir("fmus") / "build"
    if os.environ.get(CACHE_ENV):
        return Path(os.environ[CACHE_ENV]).expanduser() / "fmus"
    import platformdirs

    from cosim import __version__

    return platformdirs.user_cache_path("cosim") / __version__ / "fmus"


def prebuilt_dir() -> Path:
    """The prebuilt FMUs and stepping loops of a release wheel (may not exist)."""
    return data_dir("fmus") / "prebuilt"
