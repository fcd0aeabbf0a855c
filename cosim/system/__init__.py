"""From a run description to a checked system of participants, ready to run.

:func:`load_system` reads a run file or an SSP (dispatching on the file type), applies
overrides and builds; :func:`build_system` checks a :class:`cosim.description.RunSpec` against
the FMUs and controllers and instantiates nothing that has a problem.
"""

from cosim.system.build import System, build_system
from cosim.system.load import is_ssp, load_run_spec, load_run_system, load_system
from cosim.system.overrides import apply_overrides, parse_override

__all__ = ["System", "apply_overrides", "build_system", "is_ssp", "load_run_spec", "load_run_system", "load_system",
           "parse_override"]
