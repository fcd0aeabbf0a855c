"""The FMI variable types a plant definition may use: names in FMI 2.0 and 3.0, C field types, ranges."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

DEFAULT_MAX_SIZE = 255  # bytes of a String or Binary variable unless max_size says otherwise


@dataclass(frozen=True)
class TypeInfo:
    """One FMI variable type: its FMI 3.0 and FMI 2.0 names, C field types and value range."""

    name: str  # FMI 3.0 element name
    fmi2: str | None  # FMI 2.0 element name; None: FMI 3.0 only
    kind: Literal["float", "integer", "boolean", "string", "binary", "enumeration"]
    c_fmi2: str  # C type of the field in an FMI 2.0 build
    c_fmi3: str  # ... in an FMI 3.0 build
    low: int | None = None  # range of an integer type
    high: int | None = None


def _int(name, bits, signed, fmi2=None, c2=None):
    low, high = (-(2 ** (bits - 1)), 2 ** (bits - 1) - 1) if signed else (0, 2 ** bits - 1)
    c = f"{'' if signed else 'u'}int{bits}_t"
    return TypeInfo(name, fmi2, "integer", c2 or c, c, low, high)


TYPE_INFO = {t.name: t for t in (
    TypeInfo("Float64", "Real", "float", "double", "double"),
    TypeInfo("Float32", None, "float", "float", "float"),
    _int("Int8", 8, True), _int("UInt8", 8, False), _int("Int16", 16, True), _int("UInt16", 16, False),
    _int("Int32", 32, True, fmi2="Integer", c2="int"), _int("UInt32", 32, False),
    _int("Int64", 64, True), _int("UInt64", 64, False),
    TypeInfo("Boolean", "Boolean", "boolean", "int", "bool"),
    TypeInfo("String", "String", "string", "char", "char"),
    TypeInfo("Binary", None, "binary", "unsigned char", "unsigned char"),
    TypeInfo("Enumeration", "Enumeration", "enumeration", "int", "int64_t", -(2 ** 31), 2 ** 31 - 1),
)}
TYPE_ALIASES = {"Real": "Float64", "Integer": "Int32"}  # the FMI 2.0 names of model.yaml
TYPES = tuple(TYPE_INFO) + tuple(TYPE_ALIASES)
