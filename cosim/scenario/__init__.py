"""The YAML run-file reader: safe YAML with line numbers -> a checked run description.

:func:`load_run` reads a file, :func:`parse_run_text` a string; both return a
:class:`cosim.description.RunSpec` and raise one :class:`cosim.errors.ConfigError` listing every
structural problem. What needs the FMUs and controllers is checked by :mod:`cosim.system`.
"""

from cosim.scenario.run_file import load_run, parse_run, parse_run_text

__all__ = ["load_run", "parse_run", "parse_run_text"]
