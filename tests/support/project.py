"""Where the project's files are, and the gate for real dependencies, for every test module.

A test may skip only where a real dependency is missing, and never under CI (``CI=true``): there
a missing dependency is an installation bug of ``.ci/run`` and fails the test.
"""

from __future__ import annotations

import importlib
import os
import shutil
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "scenarios"
UNDER_CI = os.environ.get("CI", "").lower() in ("1", "true", "yes")


def require_module(name: str, reason: str = ""):
    """Import and return module ``name``; skip the test if it is missing (fail under CI)."""
    try:
        return importlib.import_module(name)
    except Exception as exc:  # ImportError, or OSError from a missing shared library
        message = f"{name} is not importable ({exc}){': ' + reason if reason else ''}"
        if UNDER_CI:
            pytest.fail(f"CI=true but {message}", pytrace=False)
        pytest.skip(message)
TEST_FMU_SOURCES = ROOT / "tests" / "fmus" / "sources"  # FMUs that exist only for tests


def require_program(name: str, package: str):
    """The path of the program ``name``; skip the test if it is not installed (fail under CI)."""
    path = shutil.which(name)
    if path is None:
        message = f"{name} is not installed (apt-get install {package})"
        if UNDER_CI:
            pytest.fail(f"CI=true but {message}", pytrace=False)
        pytest.skip(message)
    return path
