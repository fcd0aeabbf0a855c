"""Run files: safe YAML with line numbers -> checked dataclasses -> a system ready to run."""

from cosim.scenario.build import System, apply_overrides, build_system, parse_override
from cosim.scenario.schema import RunSpec, load_run, parse_run_text

__all__ = ["System", "RunSpec", "apply_overrides", "build_system", "load_run", "parse_override",
           "parse_run_text", "load_system"]


def load_system(path, overrides=None) -> System:
    """Read, validate and build the run file at ``path`` (overrides: participant -> {param: value}).

    An ``.ssp`` archive is read with :func:`cosim.ssp.load_ssp_run` (its default experiment, every
    component as an FMU participant).
    """
    if str(path).lower().endswith(".ssp"):
        from cosim.ssp import load_ssp_run

        spec = load_ssp_run(path)
    else:
        spec = load_run(path)
    if overrides:
        spec = apply_overrides(spec, overrides)
    return build_system(spec)
