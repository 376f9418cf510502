"""A system's parameter values in one precedence order, the scenario sets that go on top,
and the values as the SSD declares them.

The order (SSP 1.0, ParameterBinding: a later binding wins over an earlier one of the
same level, a system-level binding over a component's; a scenario is a system-level set
applied after the SSD's own; ``--param`` overrides everything)::

    component bindings < system bindings < scenario < --param COMPONENT.VARIABLE=VALUE

``settings`` is that order. The master applies its result to the FMUs (system.py);
``declared_values`` gives the same values without loading an FMU, typed and in the
units the SSD's connectors declare, for a reader of the system that runs no FMU (a
monolithic reference, a sweep's nominal values).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import UserError
from ..units import convert, units_of
from .model import ParameterBinding, ParameterValue, SystemStructure
from .reader import read_parameter_set, read_parameter_units
from ..value_types import typed

PARAM_ORIGIN = "--param"


@dataclass(frozen=True)
class Setting:
    """One value for one variable, and where it comes from."""

    component: str  # "" for a connector of the system itself
    variable: str
    value: ParameterValue | str  # str: the text of a --param, typed by whoever applies it
    origin: str  # the .ssv file or SSD that gives it, or "--param"

    @property
    def name(self) -> str:
        return f"{self.component}.{self.variable}" if self.component else self.variable


def parse_param(text: str) -> tuple[str, str, str]:
    """``COMPONENT.VARIABLE=VALUE`` -> (component, variable, value text)."""
    name, sep, value = text.partition("=")
    component, dot, variable = name.strip().partition(".")
    if not sep or not dot or not component or not variable:
        raise UserError(f"--param {text!r}: expected COMPONENT.VARIABLE=VALUE")
    return component, variable, value.strip()


def find_scenario(spec: SystemStructure, name: str) -> Path:
    """Scenario ``name``: the system-level set scenario_NAME.ssv (or NAME.ssv) shipped with the system."""
    found = spec.find_resource(f"scenario_{name}.ssv") or spec.find_resource(f"{name}.ssv")
    if found is None:
        known = sorted({p.stem.removeprefix("scenario_") for p in spec.base_dir.rglob("scenario_*.ssv")})
        raise UserError(f"--scenario {name}: no such scenario next to {spec.ssd_path} "
                        f"(scenarios: {', '.join(known) or 'none'})")
    return found


def add_scenario(spec: SystemStructure, name: str) -> Path:
    """Put scenario ``name`` on top of the system's own sets (with the units it defines); its file."""
    found = find_scenario(spec, name)
    spec.parameter_bindings.append(ParameterBinding(source=found, values=read_parameter_set(found)))
    for unit_name, unit in read_parameter_units(found).items():
        spec.units.setdefault(unit_name, unit)
    return found


def settings(spec: SystemStructure, overrides=()) -> dict[str, Setting]:
    """Every value the system's sets and ``overrides`` (--param texts) give, by name, the winner of
    each name in the precedence order; the names in the order they first appear."""
    found: dict[str, Setting] = {}

    def put(setting: Setting) -> None:
        found[setting.name] = setting

    for cspec in spec.components.values():
        for binding in cspec.parameter_bindings:
            origin = str(binding.source or spec.ssd_path)
            for name, value in binding.named_values().items():
                put(Setting(cspec.name, name, value, origin))
    for binding in spec.parameter_bindings:
        origin = str(binding.source or spec.ssd_path)
        for name, value in binding.named_values().items():
            component, dot, variable = name.partition(".")
            put(Setting(component, variable, value, origin) if dot else Setting("", name, value, origin))
    for text in overrides:
        component, variable, value = parse_param(text)
        put(Setting(component, variable, value, PARAM_ORIGIN))
    return found


def declared_values(spec: SystemStructure, overrides=()) -> tuple[dict[str, dict[str, Any]], list[str]]:
    """``{component: {variable: value}}`` of every set and override, and the names nothing takes.

    Without the FMUs, a component's variables are its connectors and the names its own
    bindings give. Each value is typed as the SSD declares it (the connector's type,
    else the type of the value it overrides) and converted into the connector's unit
    by the rule the master applies to FMU variables. As in SSP, a name of a set that
    no variable takes is ignored; a --param naming none is an error.
    """
    units = units_of(spec.units)
    values: dict[str, dict[str, Any]] = {name: {} for name in spec.components}
    kinds: dict[tuple[str, str], str] = {}
    ignored = []
    for cspec in spec.components.values():
        for binding in cspec.parameter_bindings:
            for name, value in binding.named_values().items():
                kinds.setdefault((cspec.name, name), value.type)
    for setting in settings(spec, overrides).values():
        cspec = spec.components.get(setting.component)
        connector = cspec.connectors.get(setting.variable) if cspec is not None else None
        known = connector is not None or (setting.component, setting.variable) in kinds
        if not known:
            if setting.origin == PARAM_ORIGIN:
                raise UserError(f"--param {setting.name}: no such parameter in {spec.ssd_path}")
            ignored.append(setting.name)
            continue
        kind = (connector.type if connector is not None else None) or kinds.get((setting.component, setting.variable))
        value, where = setting.value, f"{setting.origin}: {setting.name}"
        if isinstance(value, ParameterValue):
            kind = kind or value.type
            value = value.value if not (setting.value.type == "Real" and kind == "Real") else \
                convert(value.value, value.unit, connector.unit if connector else None, units, where)
        if kind is None:  # a --param of a connector of no declared type: its text
            values[setting.component][setting.variable] = value
            continue
        try:
            values[setting.component][setting.variable] = typed(kind, value)
        except ValueError:
            raise UserError(f"{where}: {value!r} is not a valid {kind}") from None
    return values, ignored
