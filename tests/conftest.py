"""Shared fixtures: the project's real FMUs, built once per session, and dependency gates.

A test may skip only where a real dependency is missing, and never under CI (``CI=true``): there
a missing dependency is an installation bug of ``.ci/run`` and fails the test.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from project import ROOT, SCENARIOS, TEST_FMU_SOURCES


@pytest.fixture(scope="session")
def built_fmus() -> dict[str, Path]:
    """Build (incrementally) and return the project's FMUs keyed by file stem.

    Keys: ``"VehicleLongitudinal"`` (FMI 2.0), ``"VehicleLongitudinal-fmi3"`` (FMI 3.0), and the
    same for every plant in ``fmus/``.
    """
    from cosim.fmubuild import build_all

    return {result.path.stem: result.path for result in build_all() if result.group == "plant"}


@pytest.fixture(scope="session")
def zoo_fmus() -> dict[str, Path]:
    """The conformance zoo of ``fmus/zoo/`` (FMI features, not plants), keyed like
    :func:`built_fmus`: ``"ZooTypes"`` (FMI 2.0), ``"ZooTypes-fmi3"``, ``"ZooArrays-fmi3"`` (FMI 3.0
    only), ..."""
    from cosim.fmubuild import build_all

    return {result.path.stem: result.path for result in build_all() if result.group == "zoo"}


@pytest.fixture(scope="session")
def test_fmus(tmp_path_factory) -> dict[str, Path]:
    """FMUs that exist only for tests (``tests/fmus/sources/<Name>/``), built on the project's C framework.

    Keys as for :func:`built_fmus`: ``"Faulty"`` (FMI 2.0) and ``"Faulty-fmi3"``.
    """
    from cosim.fmubuild import build_all

    source = tmp_path_factory.mktemp("test-fmu-sources")
    (source / "framework").symlink_to(ROOT / "fmus" / "framework", target_is_directory=True)
    for model in TEST_FMU_SOURCES.glob("*/model.yaml"):
        (source / model.parent.name).symlink_to(model.parent, target_is_directory=True)
    return {r.path.stem: r.path for r in build_all(source_dir=source, build_dir=source / "build")}


@pytest.fixture(scope="session")
def hostile_fmus(tmp_path_factory) -> dict[str, Path]:
    """VehicleLongitudinal rebuilt with code injected into every FMI function, which misbehaves
    as ``$COSIM_HOSTILE`` says (:mod:`hostile_fmus`): ``{"fmi2": path, "fmi3": path}``."""
    from hostile_fmus import build_hostile_fmus

    return build_hostile_fmus(tmp_path_factory.mktemp("hostile-fmus"))


@pytest.fixture(scope="session")
def paper1_ssp(built_fmus, tmp_path_factory):
    """``scenarios/paper1_adaptive.yaml`` exported with ``cosim export-ssp`` (once per session)."""
    from cosim.export.ssp import export_ssp

    out = tmp_path_factory.mktemp("ssp") / "paper1_adaptive.ssp"
    report = export_ssp(SCENARIOS / "paper1_adaptive.yaml", out)
    return report
