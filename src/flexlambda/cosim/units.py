"""Unit conversion on connections: SSP/FMI units as ``SI = factor * value + offset``."""
from __future__ import annotations

from ..errors import UserError
from ..ssp.model import Unit


def unit_from_fmpy(unit) -> Unit:
    """An fmpy ``Unit`` from a modelDescription as an SSP ``Unit``."""
    base = unit.baseUnit
    if base is None:
        return Unit(name=unit.name)
    exponents = tuple((s, getattr(base, s)) for s in ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
                      if getattr(base, s))
    return Unit(name=unit.name, exponents=exponents, factor=base.factor, offset=base.offset)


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
