"""XML Schema literals for the XML cosim writes (modelDescription.xml, SSD, SSV).

``xs_double`` is the one formatter of Real values: FMI's and SSP's schemas type them as
``xs:double``, whose literals for the non-finite values are ``INF``, ``-INF`` and ``NaN``;
Python's ``repr`` (``inf``, ``nan``) would make the document schema-invalid. The pythonfmu slave
modules (:mod:`cosim.export.pythonfmu_slaves`) run without cosim and carry their own copy (checked equal
by the tests).
"""

from __future__ import annotations

import math


def xs_double(value: float) -> str:
    """``value`` as an ``xs:double`` literal: ``repr`` (exact, round-trips) when finite, else
    ``INF``, ``-INF`` or ``NaN``."""
    value = float(value)
    if math.isnan(value):
        return "NaN"
    if math.isinf(value):
        return "INF" if value > 0 else "-INF"
    return repr(value)
