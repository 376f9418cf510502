"""Units: the table of the SI units our FMUs declare, and conversion between any two units.

A unit is ``SI value = factor * value + offset`` with SI base-unit exponents
(FMI/SSP BaseUnit). One table serves the modelDescription post-processing
(it writes ``<UnitDefinitions>``), the SSP reader and checks (two units are
compatible when their exponents match), and the conversion of values on
connections and of parameter values, in the master and in any other reader of
a system's parameter sets (``units_of``).
"""
from __future__ import annotations

from dataclasses import dataclass

from .errors import UserError

# The SI base units of an FMI/SSP BaseUnit, in the order the standards list them.
BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


@dataclass(frozen=True)
class Unit:
    """An SSP unit: SI base-unit exponents plus ``SI = factor * value + offset``."""

    name: str
    exponents: tuple[tuple[str, int], ...] = ()
    factor: float = 1.0
    offset: float = 0.0

    def same_dimension(self, other: "Unit") -> bool:
        return dict(self.exponents) == dict(other.exponents)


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
    "N/s": ({"kg": 1, "m": 1, "s": -3}, 1.0),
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


def unit_from_fmpy(unit) -> Unit:
    """An fmpy ``Unit`` from a modelDescription as an SSP ``Unit``."""
    base = unit.baseUnit
    if base is None:
        return Unit(name=unit.name)
    exponents = tuple((s, getattr(base, s)) for s in BASE_UNITS
                      if getattr(base, s))
    return Unit(name=unit.name, exponents=exponents, factor=base.factor, offset=base.offset)


def _table_unit(name: str) -> Unit:
    exponents, factor = UNITS[name]
    return Unit(name=name, exponents=tuple((s, exponents[s]) for s in BASE_UNITS if s in exponents), factor=factor)


def units_of(system_units: dict[str, Unit], fmu_units=()) -> dict[str, Unit]:
    """Every unit a system's values may be given in: the SSD's and its .ssv files' definitions
    win over the FMUs' ``<UnitDefinitions>`` (fmpy ``Unit``s), which win over this module's table."""
    units = {name: _table_unit(name) for name in UNITS}
    declared: dict[str, Unit] = {}
    for unit in fmu_units:
        if unit.baseUnit is not None:  # a unit without one says nothing about its dimension
            declared.setdefault(unit.name, unit_from_fmpy(unit))
    units.update(declared)
    units.update(system_units)
    return units


def convert(value: float, unit: str | None, to_unit: str | None, units: dict[str, Unit], where: str) -> float:
    """``value`` given in ``unit`` expressed in ``to_unit`` (unchanged when no conversion is needed)."""
    factor, offset = conversion(unit, to_unit, units, where)
    return value if (factor, offset) == (1.0, 0.0) else factor * value + offset


def conversion(start_unit: str | None, end_unit: str | None, units: dict[str, Unit],
               where: str) -> tuple[float, float]:
    """(factor, offset) with ``end = factor * start + offset``; identity when either unit is unknown/equal."""
    if not start_unit or not end_unit or start_unit == end_unit:
        return 1.0, 0.0
    missing = [u for u in (start_unit, end_unit) if u not in units]
    if missing:
        raise UserError(f"{where}: cannot convert {start_unit!r} to {end_unit!r}: "
                        f"unit {missing[0]!r} is defined neither in the SSD nor in the FMU")
    a, b = units[start_unit], units[end_unit]
    if not a.same_dimension(b):
        raise UserError(f"{where}: units {start_unit!r} and {end_unit!r} have different dimensions")
    return a.factor / b.factor, (a.offset - b.offset) / b.factor
