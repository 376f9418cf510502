"""The SI units our FMUs use, as FMI/SSP BaseUnit exponents.

One table serves both the modelDescription post-processing (it writes
``<UnitDefinitions>``) and the SSP checks (two units are compatible when their
exponents match).
"""
from __future__ import annotations

from ..errors import UserError

BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")

# unit name -> (exponents of the SI base units, factor); SI value = factor * value
UNITS: dict[str, tuple[dict[str, int], float]] = {
    "1": ({}, 1.0),
    "m": ({"m": 1}, 1.0),
    "mm": ({"m": 1}, 1e-3),
    "kg": ({"kg": 1}, 1.0),
    "s": ({"s": 1}, 1.0),
    "rad": ({"rad": 1}, 1.0),
    "deg": ({"rad": 1}, 3.141592653589793 / 180.0),
    "1/s": ({"s": -1}, 1.0),
    "Hz": ({"s": -1}, 1.0),
    "1/s2": ({"s": -2}, 1.0),
    "m/s": ({"m": 1, "s": -1}, 1.0),
    "m/s2": ({"m": 1, "s": -2}, 1.0),
    "rad/s": ({"rad": 1, "s": -1}, 1.0),
    "rad/s2": ({"rad": 1, "s": -2}, 1.0),
    "N": ({"kg": 1, "m": 1, "s": -2}, 1.0),
    "N.m": ({"kg": 1, "m": 2, "s": -2}, 1.0),
    "N/m": ({"kg": 1, "s": -2}, 1.0),
    "N.s": ({"kg": 1, "m": 1, "s": -1}, 1.0),
    "N.s/m": ({"kg": 1, "s": -1}, 1.0),
    "N.s2/m": ({"kg": 1}, 1.0),
    "N.m2": ({"kg": 1, "m": 3, "s": -2}, 1.0),
    "kg.m2": ({"kg": 1, "m": 2}, 1.0),
    "kg/m": ({"kg": 1, "m": -1}, 1.0),
    "kg/m3": ({"kg": 1, "m": -3}, 1.0),
    "Pa": ({"kg": 1, "m": -1, "s": -2}, 1.0),
    "1/m": ({"m": -1}, 1.0),
}


def unit_exponents(name: str) -> dict[str, int]:
    """The SI base-unit exponents of a known unit; UserError for an unknown one."""
    try:
        return UNITS[name][0]
    except KeyError:
        known = ", ".join(UNITS)
        raise UserError(f"unknown unit {name!r} (known: {known})") from None


def unit_factor(name: str) -> float:
    unit_exponents(name)
    return UNITS[name][1]
