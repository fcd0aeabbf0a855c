"""SSP units: ``ssc:Unit`` definitions (SI base-unit exponents, factor, offset) and conversions.

An SSP unit is ``value_SI = factor * value + offset`` in the base units kg, m, s, A, K, mol, cd,
rad. Two units convert into each other when their exponents agree:
``target = (factor_s * source + offset_s - offset_t) / factor_t``. :data:`KNOWN` defines the units
cosim writes on export (its own unit table in :mod:`cosim.master.connections`, plus the SI units its
FMUs and controllers declare); an imported file's own ``ssd:Units`` take precedence.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

BASE = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


@dataclass(frozen=True)
class UnitDef:
    name: str
    exponents: tuple[int, ...]  # in BASE order
    factor: float = 1.0
    offset: float = 0.0

    def attributes(self) -> dict[str, str]:
        attrib = {b: str(e) for b, e in zip(BASE, self.exponents) if e}
        if self.factor != 1.0:
            attrib["factor"] = repr(self.factor)
        if self.offset != 0.0:
            attrib["offset"] = repr(self.offset)
        return attrib


def _u(name, factor=1.0, offset=0.0, **exponents) -> UnitDef:
    return UnitDef(name, tuple(int(exponents.get(b, 0)) for b in BASE), factor, offset)


KNOWN = {u.name: u for u in (
    _u("1"), _u("%", 0.01), _u("rad", rad=1), _u("deg", math.pi / 180.0, rad=1),
    _u("rad/s", rad=1, s=-1), _u("deg/s", math.pi / 180.0, rad=1, s=-1),
    _u("rpm", 2.0 * math.pi / 60.0, rad=1, s=-1), _u("rad/s2", rad=1, s=-2),
    _u("m", m=1), _u("km", 1000.0, m=1), _u("mm", 0.001, m=1),
    _u("s", s=1), _u("ms", 0.001, s=1),
    _u("m/s", m=1, s=-1), _u("km/h", 1.0 / 3.6, m=1, s=-1),
    _u("m/s2", m=1, s=-2), _u("m/s^2", m=1, s=-2),
    _u("kg", kg=1), _u("N", kg=1, m=1, s=-2), _u("N/rad", kg=1, m=1, s=-2, rad=-1),
    _u("kg.m2", kg=1, m=2), _u("kg*m^2", kg=1, m=2), _u("kg/m3", kg=1, m=-3), _u("m2", m=2),
    _u("Nm", kg=1, m=2, s=-2), _u("N.m", kg=1, m=2, s=-2), _u("W", kg=1, m=2, s=-3), _u("K", K=1),
)}


def conversion(source: UnitDef, target: UnitDef) -> tuple[float, float] | None:
    """``(scale, offset)`` with ``target = scale * source + offset``, or None if incompatible."""
    if source.exponents != target.exponents:
        return None
    if source == target or (source.factor == target.factor and source.offset == target.offset):
        return 1.0, 0.0
    scale = source.factor / target.factor
    return scale, (source.offset - target.offset) / target.factor
