"""The SSP reader (System Structure and Parameterization, SSP 1.0): an SSP -> a run description.

* :func:`load_ssp_run` (``cosim run SYSTEM.ssp``): the run description of an .ssp written by any
  tool (:mod:`cosim.ssp.run_description`), read from its SSD and SSV documents
  (:mod:`cosim.ssp.ssd`);
* :func:`expand_ssp_participants`: the ``ssp:`` participant kind of run files;
* :mod:`cosim.ssp.schema`: validation against the standard's XSDs; :mod:`cosim.ssp.units`,
  :mod:`cosim.ssp.xml`: units and safe XML, shared with the SSP writer (:mod:`cosim.export.ssp`).

See ``docs/exchange.md``.
"""

from cosim.ssp.run_description import expand_ssp_participants, load_ssp_run

__all__ = ["expand_ssp_participants", "load_ssp_run"]
