"""FMI rules for an FMU's values: which variables may be set before a run, when, and the C types of
the getters and setters.

:func:`start_value_problem` says which FMI rule forbids setting a variable before or during
initialisation (the causality x variability x initial tables of FMI 2.0 section 2.2.7 and FMI
3.0 section 2.4.7); :func:`start_phase` says in which state a permitted value is set;
:func:`c_type` gives the ctypes element type of a type's get / set functions per FMI version.
"""

from __future__ import annotations

import ctypes
from typing import Any, Literal

Phase = Literal["configuration", "instantiated", "initialization"]

_C_TYPES = {
    "Float64": ctypes.c_double, "Float32": ctypes.c_float, "Int8": ctypes.c_int8, "UInt8": ctypes.c_uint8,
    "Int16": ctypes.c_int16, "UInt16": ctypes.c_uint16, "Int32": ctypes.c_int32, "UInt32": ctypes.c_uint32,
    "Int64": ctypes.c_int64, "UInt64": ctypes.c_uint64, "Boolean": ctypes.c_bool, "Enumeration": ctypes.c_int64,
    "Clock": ctypes.c_bool, "String": ctypes.c_char_p, "Binary": ctypes.c_void_p,
}


def c_type(fmi_type: str, fmi_version: int) -> Any:
    """The C element type of the getter / setter of ``fmi_type`` in FMI ``fmi_version``
    (FMI 1.0 Boolean is a char, FMI 2.0 Boolean an int; an Enumeration is an int before FMI 3.0)."""
    if fmi_version < 3:
        special = {"Boolean": ctypes.c_int if fmi_version == 2 else ctypes.c_char, "Enumeration": ctypes.c_int,
                   "Int32": ctypes.c_int}
        if fmi_type in special:
            return special[fmi_type]
    return _C_TYPES[fmi_type]



def start_value_problem(causality: str, variability: str, initial: str | None, fmi_version: int) -> str | None:
    """Why FMI ``fmi_version`` forbids giving a variable a value before the run, or None.

    FMI 2.0 / 3.0: a variable can be set in Instantiated state when its variability is not
    constant and its initial is exact or approx, in Initialization Mode when its initial is exact;
    an input can always be set; a structural parameter (FMI 3.0) only in Configuration Mode; the
    independent variable never. FMI 1.0: parameters and inputs, and variables with a start value.
    """
    version = f"FMI {fmi_version}.0"
    if causality == "independent":
        return f"it is the independent variable (time); {version} never lets it be set"
    if variability == "constant":
        return f"it is a constant; {version} never lets a constant be set"
    if causality in ("input", "parameter", "structuralParameter"):
        return None
    if fmi_version == 1:
        return None if initial != "calculated" else (
            f"it has causality '{causality}' and no start value; FMI 1.0 lets only parameters, inputs and "
            f"variables with a start value be set")
    if initial in ("exact", "approx"):
        return None
    return (f"it has causality '{causality}', variability '{variability}' and initial '{initial}'; {version} "
            f"lets a variable be set before or during initialisation only with initial 'exact' or 'approx' "
            f"(or as an input or parameter)")


def start_phase(causality: str) -> Phase:
    """When a permitted value is set: structural parameters in Configuration Mode (FMI 3.0),
    inputs in Initialization Mode (FMI 2.0 does not let them be set in Instantiated state), every
    other permitted variable in Instantiated state (allowed for initial 'exact' and 'approx')."""
    if causality == "structuralParameter":
        return "configuration"
    if causality == "input":
        return "initialization"
    return "instantiated"
