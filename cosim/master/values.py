"""The value types of the participant protocol: the FMI variable types, their kinds and ranges.

Every FMI 1.0 / 2.0 / 3.0 variable type maps to one :class:`FMIType`, named as in FMI 3.0
(FMI 1.0 / 2.0 ``Real`` is ``Float64``, ``Integer`` is ``Int32``; an ``Enumeration`` travels as
an integer, Int32 in FMI 1.0 / 2.0 and Int64 in FMI 3.0). Values travel exactly:

* ``Float64`` / ``Float32`` (kind ``Real``) as float64 in the exchange arrays (a Float32 is
  rounded to float32 when it is set);
* every integer type, ``Boolean``, ``Enumeration``, ``String`` and ``Binary`` as Python ``int``,
  ``bool``, ``str`` and ``bytes``, so an Int64 or UInt64 keeps all its digits.

:func:`value_problem` says why a value does not fit a type (range of the integer types included).
The C types of the FMI API and the rules for setting a variable before a run are FMU matters:
:mod:`cosim.participants.fmi_rules`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

Kind = Literal["Real", "Integer", "Boolean", "String", "Binary", "Enumeration", "Clock"]


@dataclass(frozen=True)
class FMIType:
    """One FMI variable type: its kind, value range and the types of its recorded columns."""

    name: str
    kind: Kind
    low: int | None = None
    high: int | None = None
    numpy: str = "object"  # dtype of a recorded column
    arrow: str = "string"  # pyarrow type of a Parquet column


def _int(name: str, bits: int, signed: bool) -> FMIType:
    low, high = (-(2 ** (bits - 1)), 2 ** (bits - 1) - 1) if signed else (0, 2 ** bits - 1)
    prefix = "" if signed else "u"
    return FMIType(name, "Integer", low, high, f"{prefix}int{bits}", f"{prefix}int{bits}")


FMI_TYPES: dict[str, FMIType] = {t.name: t for t in (
    FMIType("Float64", "Real", numpy="float64", arrow="float64"),
    FMIType("Float32", "Real", numpy="float32", arrow="float32"),
    _int("Int8", 8, True), _int("UInt8", 8, False), _int("Int16", 16, True), _int("UInt16", 16, False),
    _int("Int32", 32, True), _int("UInt32", 32, False), _int("Int64", 64, True), _int("UInt64", 64, False),
    FMIType("Boolean", "Boolean", numpy="bool", arrow="bool_"),
    FMIType("String", "String"),
    FMIType("Binary", "Binary", arrow="binary"),
    FMIType("Enumeration", "Enumeration", -(2 ** 63), 2 ** 63 - 1, "int64", "int64"),
    FMIType("Clock", "Clock", numpy="bool", arrow="bool_"),
)}

_FMI2_NAMES = {"Real": "Float64", "Integer": "Int32"}
FLOAT32_MAX = 3.4028234663852886e38  # the largest finite float32


def fmi_type_name(md_type: str, fmi_version: int) -> str:
    """The FMIType name of a model description's variable type (``Real`` -> ``Float64``)."""
    return _FMI2_NAMES.get(md_type, md_type) if fmi_version < 3 else md_type


def enumeration_range(fmi_version: int) -> tuple[int, int]:
    """Values an Enumeration can carry: Int32 in FMI 1.0 / 2.0, Int64 in FMI 3.0."""
    return (-(2 ** 31), 2 ** 31 - 1) if fmi_version < 3 else (-(2 ** 63), 2 ** 63 - 1)


def value_problem(fmi_type: str, value: Any, fmi_version: int = 3) -> str | None:
    """Why ``value`` is not a value of ``fmi_type`` (None when it is)."""
    t = FMI_TYPES[fmi_type]
    if t.kind == "Real":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return f"expected a number, got {shown(value)}"
        try:
            number = float(value)
        except OverflowError:
            return f"{shown(value)} is too large for {fmi_type} (at most about 1.8e308)"
        if fmi_type == "Float32" and math.isfinite(number) and abs(number) > FLOAT32_MAX:
            return f"{shown(value)} is out of the range of Float32 (about -3.4e38 .. 3.4e38)"
        return None
    if t.kind in ("Integer", "Enumeration"):
        if isinstance(value, bool) or not isinstance(value, int):
            if isinstance(value, float) and value.is_integer():
                value = int(value)
            else:
                return f"expected an integer, got {shown(value)}"
        low, high = enumeration_range(fmi_version) if t.kind == "Enumeration" else (t.low, t.high)
        if not low <= value <= high:
            return f"{shown(value)} is out of the range of {fmi_type} ({low} .. {high})"
        return None
    if t.kind == "Boolean":
        return None if isinstance(value, bool) else f"expected true or false, got {value!r}"
    if t.kind == "String":
        if not isinstance(value, str):
            return f"expected a string, got {shown(value)}"
        if "\0" in value:  # FMI passes a String as a C string: the FMU would see it cut at the NUL
            cut = value[:value.index("\0")]
            return (f"{shown(value)} holds a NUL character, which a String cannot carry (the FMU would get "
                    f"only {shown(cut)})")
        return None
    if t.kind == "Binary":
        if isinstance(value, (bytes, bytearray)):
            return None
        if isinstance(value, str):
            try:
                bytes.fromhex(value.removeprefix("0x"))
                return None
            except ValueError:
                pass
        return f"expected bytes or a string of hexadecimal byte values ('0a1b'), got {value!r}"
    return f"{fmi_type} variables cannot be given a value"


def shown(value: Any) -> str:
    """``value`` for a message; an integer of more than 20 digits by its first digits and its
    length (a 401-digit number is not printed whole), a long string by its start."""
    if isinstance(value, str) and len(value) > 60:
        return f"{value[:40]!r}... ({len(value)} characters)"
    if isinstance(value, int) and not isinstance(value, bool):
        if value.bit_length() > 13000:  # str() of it would fail (Python's limit on int digits)
            return f"an integer of about {int(value.bit_length() * 0.30103) + 1} digits"
        digits = str(abs(value))
        if len(digits) > 20:
            return f"{'-' if value < 0 else ''}{digits[:6]}... ({len(digits)} digits)"
    return repr(value)


def exact_value(fmi_type: str, value: Any) -> Any:
    """``value`` (checked by :func:`value_problem`) as the Python value of its type."""
    kind = FMI_TYPES[fmi_type].kind
    if kind == "Real":
        return float(value)
    if kind in ("Integer", "Enumeration"):
        return int(value)
    if kind == "Binary":
        return bytes.fromhex(value.removeprefix("0x")) if isinstance(value, str) else bytes(value)
    return value
