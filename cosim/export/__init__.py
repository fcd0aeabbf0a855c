"""What leaves cosim for other tools.

* :mod:`cosim.export.ssp`: a run file as an SSP 1.0 archive (``cosim export-ssp``);
* :mod:`cosim.export.controller_fmu`: a registered controller as an FMU (``cosim export-controller``);
* :mod:`cosim.export.table_fmu`: a source participant as a table FMU;
* :mod:`cosim.export.pythonfmu_slaves`: the code that runs inside those FMUs, without cosim;
* :mod:`cosim.export.external`: run an exported SSP in libcosim or Ecos (interoperability checks).

Nothing is imported here, so ``import cosim.export.controller_fmu`` does not load the SSP stack.
"""
