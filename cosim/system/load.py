"""Load a run: dispatch on the file type to its reader, apply overrides, build the system.

``FILE.ssp`` is read by :mod:`cosim.ssp`, anything else as a YAML run file by
:mod:`cosim.scenario`; both give a :class:`cosim.description.RunSpec`, which
:func:`cosim.system.build.build_system` turns into a checked :class:`System`.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from cosim.description import RunSpec
from cosim.errors import ConfigError, Problem
from cosim.scenario import load_run
from cosim.ssp import load_ssp_run
from cosim.system.build import System, build_system
from cosim.system.overrides import apply_overrides


def is_ssp(path) -> bool:
    """True for an SSP archive (by its suffix, as every SSP tool does), a bare ``.ssd`` or a folder
    holding a SystemStructure.ssd: never read as YAML."""
    from cosim.ssp.archive import is_ssp_input

    return is_ssp_input(path)


def load_system(path, overrides=None) -> System:
    """Read, validate and build the run file at ``path`` (overrides: participant -> {param: value}).

    An ``.ssp`` archive is read with :func:`cosim.ssp.load_ssp_run` (its default experiment, every
    component as an FMU participant).
    """
    spec = load_ssp_run(path) if is_ssp(path) else load_run(path)
    if overrides:
        spec = apply_overrides(spec, overrides)
    return build_system(spec)


def load_run_system(path, overrides=None, step=None, stop=None, algorithm=None) -> System:
    """Build the system of a run file or an .ssp, with optional step, stop time and ordering."""
    return build_system(load_run_spec(path, overrides, step, stop, algorithm))


def load_run_spec(path, overrides=None, step=None, stop=None, algorithm=None) -> RunSpec:
    """The checked run description of a run file or an .ssp (optional step, stop time and
    ordering, overrides applied), before any FMU is loaded: what :func:`load_run_system` builds."""
    if is_ssp(path):
        spec = load_ssp_run(Path(path), step=step, stop=stop, algorithm=algorithm)
    else:
        if step is not None or stop is not None:
            raise ConfigError([Problem(str(path), None, "", "--step and --stop are for .ssp files; set time: "
                                                            "in the run file")])
        spec = load_run(path)
        if algorithm:
            spec = replace(spec, algorithm=algorithm)
    if overrides:
        spec = apply_overrides(spec, overrides)
    return spec
