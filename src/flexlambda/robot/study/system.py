"""The project's system as parameter sets: which values each component gets.

The source of truth is the SSP description: ssp/LambdaRobot.ssd binds
parameter files to components, and a scenario file (ssp/scenario_NAME.ssv)
overrides ``COMPONENT.VARIABLE`` values on top. The monolithic reference and
the co-simulation read the same files, so both run the same experiment.
"""
from __future__ import annotations

from pathlib import Path

from ..control.controllers import KINDS
from ...cosim.errors import UserError
from ..parameters import plain_values, project_ssp_dir, read_ssv
from ...cosim.ssp.reader import read_system

SCENARIOS = ("undisturbed", "friction", "ee_force", "combined")
SYSTEM_FILE = "LambdaRobot.ssd"


def scenario_file(name: str, ssp_dir: Path | None = None) -> Path:
    if name not in SCENARIOS:
        raise UserError(f"unknown scenario '{name}' (choose from {', '.join(SCENARIOS)})")
    return (ssp_dir or project_ssp_dir()) / f"scenario_{name}.ssv"


def parse_override(text: str) -> tuple[str, str, str]:
    """``COMPONENT.VARIABLE=VALUE`` -> (component, variable, value text)."""
    name, sep, value = text.partition("=")
    component, dot, variable = name.partition(".")
    if not sep or not dot or not component or not variable:
        raise UserError(f"bad parameter override '{text}' (expected COMPONENT.VARIABLE=VALUE)")
    return component, variable, value


def _typed(old, text: str, name: str):
    try:
        if isinstance(old, bool):
            if text.lower() not in ("true", "false", "1", "0"):
                raise ValueError
            return text.lower() in ("true", "1")
        if isinstance(old, int):
            return int(text)
        if isinstance(old, float):
            value = float(text)
            if value != value or value in (float("inf"), float("-inf")):
                raise ValueError
            return value
        return text
    except ValueError:
        raise UserError(f"parameter {name}: bad value '{text}'") from None


def component_parameters(scenario: str, controller: str | None = None, overrides=(),
                         ssp_dir: Path | None = None) -> dict[str, dict]:
    """Parameters of plant, friction, load and controller for a scenario."""
    ssp_dir = ssp_dir or project_ssp_dir()
    system = read_system(ssp_dir / SYSTEM_FILE)
    params: dict[str, dict] = {}
    for name, component in system.components.items():
        values: dict = {}
        for binding in component.parameter_bindings:
            try:
                values.update(plain_values(binding.named_values()))
            except UserError as exc:
                raise UserError(f"{binding.source or system.ssd_path}: {exc}") from None
        params[name] = values
    layers = [(f"scenario {scenario}", read_ssv(scenario_file(scenario, ssp_dir)).items())]
    if controller is not None:
        if controller not in KINDS:
            raise UserError(f"unknown controller '{controller}' (choose from {', '.join(KINDS)})")
        layers.append(("--controller", [("controller.controller", controller)]))
    layers.append(("--param", [(f"{c}.{v}", value) for c, v, value in map(parse_override, overrides)]))
    for origin, items in layers:
        for full, value in items:
            component, _, variable = full.partition(".")
            if component not in params or variable not in params[component]:
                raise UserError(f"{origin}: no parameter '{full}' in the system")
            old = params[component][variable]
            params[component][variable] = _typed(old, value, full) if isinstance(value, str) else value
    return params
