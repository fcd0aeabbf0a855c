"""Build the plant FMUs (FMI 2.0 and 3.0) from ``fmus/``: code generation and compilation.

``cosim build-fmus`` calls :func:`build_all`. Each plant is defined once in
``fmus/<Name>/model.yaml`` (:func:`load_definition`) and implemented in ``fmus/<Name>/model.c``
on the C framework in ``fmus/framework/``; see docs/fmus.md.
"""

from __future__ import annotations

from cosim.errors import FMUBuildError
from cosim.fmubuild.build import (
    BuildResult,
    available_models,
    build_all,
    default_source_dir,
    fmu_path,
)
from cosim.fmubuild.definition import ModelDefinition, Variable
from cosim.fmubuild.reader import load_definition

__all__ = [
    "BuildResult",
    "FMUBuildError",
    "ModelDefinition",
    "Variable",
    "available_models",
    "build_all",
    "default_source_dir",
    "fmu_path",
    "load_definition",
]
