"""The typing of SSP and FMI values: one rule for the text of an .ssv attribute, a
``--param`` and a number set on an FMU variable.

It imports nothing but the standard library: FMUs use it too (their parameter sets
are read inside the FMU, in a host Python that may lack lxml).
"""
from __future__ import annotations

from typing import Any


# FMI 3.0's type names for the FMI 2.0 ones the SSP and the master speak of
FMI3_TYPES = {"Float64": "Real", "Int32": "Integer", "Boolean": "Boolean", "String": "String",
              "Enumeration": "Enumeration"}


def fmi2_type(name: str) -> str:
    """A variable's type name as FMI 2.0 (and SSP) spell it: Float64 is Real, Int32 Integer."""
    return FMI3_TYPES.get(name, name)


def typed(kind: str, value: Any) -> Any:
    """``value`` (a number, or the text of an .ssv attribute or a --param) as a value of the
    SSP/FMI type ``kind``; ValueError when it is not one.

    Real: any float; Integer and Enumeration (an FMU's enumeration is set by its
    integer): a whole number; Boolean: true/false/1/0 (any case) or a bool; String: as is.
    """
    if kind == "Real":
        return float(value)
    if kind in ("Integer", "Enumeration"):
        if isinstance(value, float) and not value.is_integer():
            raise ValueError(value)
        return int(value)
    if kind == "Boolean":
        if isinstance(value, str):
            text = value.strip().lower()
            if text not in ("true", "false", "1", "0"):
                raise ValueError(value)
            return text in ("true", "1")
        return bool(value)
    if kind == "String":
        return str(value)
    raise ValueError(f"values of type {kind} are not supported")
