"""Slave modules that :mod:`cosim.export.controller_fmu` and :mod:`cosim.export.table_fmu` package as FMUs.

These files are copied into the ``resources/`` folder of a pythonfmu FMU and run inside the
importing tool's Python interpreter. They read their configuration from a JSON file next to
them (never from code), and they import only the standard library, pythonfmu's ``Fmi2Slave`` and,
for the controller, the installed ``controllers`` package.
"""
