"""FMU parameters declared from an SSP parameter set.

The defaults of an FMU's parameters are not written in its adapter: they are
the project's .ssv files, which the build copies into the FMU's resources.
:func:`register_parameter_set` reads one and registers every entry as an FMU
parameter with its type, unit and start value; the values live in a plain
dict, so a parameter may have any name (``h``, ``time``, ``description``)
without clashing with the slave's own attributes.

The builder reads an adapter's units from its class, before any instance
exists, so an adapter also reads the files' units when its module is
imported (:func:`parameter_units` of :func:`adapter_resource`): in the FMU
they lie next to the adapter module, in its resources; while the FMU is being
built, ``flexlambda build`` names their folder in $FLEXLAMBDA_FMU_RESOURCES.

ElementTree, not lxml (nor the SSP reader, which the FMUs do not carry): this runs inside
the FMU, in a host Python that may have nothing but numpy and scipy.
"""
from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from pythonfmu import Boolean, Fmi2Causality, Fmi2Variability, Integer, Real, String

from ..errors import UserError
from ..value_types import typed

_SSV = "{http://ssp-standard.org/SSP1/SystemStructureParameterValues}"

_VARIABLE_TYPES = {"Real": Real, "Integer": Integer, "Boolean": Boolean, "String": String}


@dataclass(frozen=True)
class Declared:
    name: str
    type: str  # Real, Integer, Boolean, String
    start: Any
    unit: str | None


def _typed_value(path: Path, name: str, kind: str, raw: str | None):
    """An FMU parameter's start value: typed by the one rule (value_types), and a Real finite."""
    try:
        if raw is None:
            raise ValueError("no value")
        value = typed(kind, raw)
        if kind == "Real" and not math.isfinite(value):
            raise ValueError("not a finite number")
        return value
    except ValueError as exc:
        raise UserError(f"{path}: parameter {name!r}: bad {kind} value {raw!r} ({exc})") from None


# The file's bytes -> its parameters: the FMUs of one process read the same few files (each at
# its import, which pythonfmu runs twice, and at each instantiation).
_DECLARED: dict[bytes, tuple[Declared, ...]] = {}


def declared_parameters(path: str | Path) -> list[Declared]:
    """The parameters of an .ssv file in file order, with their types and units."""
    path = Path(path)
    try:
        content = path.read_bytes()
    except OSError as exc:
        raise UserError(f"{path}: cannot read parameter set: {exc}") from None
    if content not in _DECLARED:
        _DECLARED[content] = tuple(_parse_declared(path, content))
    return list(_DECLARED[content])


def _parse_declared(path: Path, content: bytes) -> list[Declared]:
    try:
        root = ET.fromstring(content)
    except ET.ParseError as exc:
        raise UserError(f"{path}: cannot read parameter set: {exc}") from None
    declared = []
    for par in root.iter(f"{_SSV}Parameter"):
        name, typed = par.get("name"), next(iter(par), None)
        if not name or typed is None:
            raise UserError(f"{path}: a parameter without name or value")
        kind = typed.tag.replace(_SSV, "")
        if kind not in _VARIABLE_TYPES:
            raise UserError(f"{path}: parameter {name!r}: an FMU parameter cannot be of type {kind}")
        unit = typed.get("unit")
        if kind == "Real" and unit is None:
            unit = "1"  # an .ssv may leave a dimensionless Real without unit; an FMU Real needs one
        declared.append(Declared(name, kind, _typed_value(path, name, kind, typed.get("value")), unit))
    return declared


def register_parameter_set(slave, path: str | Path, values: dict[str, Any], *,
                           variability: Fmi2Variability = Fmi2Variability.fixed,
                           on_change: Callable[[], None] | None = None) -> list[Declared]:
    """Register every parameter of the .ssv at ``path`` on ``slave``, its value kept in ``values``.

    The builder reads the units from the slave class before any instance
    exists, so the class declares them (``units``); here they must agree with
    the parameter set's, or the FMU would claim one unit and hold another.
    ``on_change`` is called when the master changes any of them (restoring an
    FMU state sets them all again, mostly to the values they have).
    """
    def setter(name: str):
        def set_value(value):
            changed = values.get(name) != value
            values[name] = value
            if changed and on_change is not None:
                on_change()
        return set_value

    declared = declared_parameters(path)
    for item in declared:
        if item.type == "Real" and slave.units.get(item.name) != item.unit:
            raise UserError(f"{path}: parameter {item.name!r} has unit {item.unit!r}, but "
                            f"{type(slave).__name__} declares {slave.units.get(item.name)!r}")
        values[item.name] = item.start
        variable = _VARIABLE_TYPES[item.type](
            item.name, causality=Fmi2Causality.parameter, variability=variability, start=item.start,
            getter=lambda name=item.name: values[name],
            setter=setter(item.name))
        slave.register_variable(variable)
    return declared


RESOURCES_ENV = "FLEXLAMBDA_FMU_RESOURCES"


def adapter_resource(module_file: str, name: str) -> Path:
    """A file an adapter ships, found when its module is imported (see the module doc)."""
    candidates = [Path(module_file).resolve().parent / name]
    if os.environ.get(RESOURCES_ENV):
        candidates.append(Path(os.environ[RESOURCES_ENV]) / name)
    for path in candidates:
        if path.is_file():
            return path
    raise UserError(f"{Path(module_file).name}: cannot find {name} (looked in "
                    f"{', '.join(str(c.parent) for c in candidates)}; set {RESOURCES_ENV} when building)")


def parameter_units(*paths: str | Path) -> dict[str, str]:
    """name -> unit of the Real parameters in the .ssv files."""
    return {item.name: item.unit for path in paths for item in declared_parameters(path) if item.type == "Real"}


def resource(slave, name: str) -> Path:
    """A file in the FMU's resources folder (at build time: the builder's staging folder)."""
    if slave.resources is None:
        raise UserError(f"{type(slave).__name__}: no resources folder to read {name} from")
    path = Path(slave.resources) / name
    if not path.is_file():
        raise UserError(f"{type(slave).__name__}: {name} is missing from the FMU's resources ({path})")
    return path
