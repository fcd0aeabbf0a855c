"""SSP (System Structure and Parameterization, SSP 1.0) export and import.

* :func:`export_ssp` (``cosim export-ssp RUN.yaml OUT.ssp``): a run file as an .ssp archive;
* :func:`load_ssp_run` (``cosim run SYSTEM.ssp``) and the ``ssp:`` participant kind of run files
  (:func:`expand_ssp_participants`): run an .ssp written by any tool;
* :mod:`cosim.ssp.schema`: validation against the standard's XSDs.

See ``docs/exchange.md``.
"""

from cosim.ssp.export import ExportReport, SSPExportError, export_ssp

__all__ = [
    "ExportReport",
    "SSPExportError",
    "expand_ssp_participants",
    "export_ssp",
    "load_run_system",
    "load_ssp_run",
]


def load_ssp_run(*args, **kwargs):
    from cosim.ssp.importer import load_ssp_run as _load

    return _load(*args, **kwargs)


def expand_ssp_participants(*args, **kwargs):
    from cosim.ssp.importer import expand_ssp_participants as _expand

    return _expand(*args, **kwargs)


def load_run_system(path, overrides=None, step=None, stop=None, algorithm=None):
    """Build the system of a run file or an .ssp, with optional step, stop time and ordering."""
    from dataclasses import replace
    from pathlib import Path

    from cosim.errors import ConfigError, Problem
    from cosim.scenario import apply_overrides, build_system, load_run

    if str(path).lower().endswith(".ssp"):
        from cosim.ssp.importer import load_ssp_run as _load

        spec = _load(Path(path), step=step, stop=stop, algorithm=algorithm)
    else:
        if step is not None or stop is not None:
            raise ConfigError([Problem(str(path), None, "", "--step and --stop are for .ssp files; set time: "
                                                            "in the run file")])
        spec = load_run(path)
        if algorithm:
            spec = replace(spec, algorithm=algorithm)
    if overrides:
        spec = apply_overrides(spec, overrides)
    return build_system(spec)
