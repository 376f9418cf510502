"""The project's system as parameter sets: which values each component gets.

The source of truth is the SSP description: ssp/LambdaRobot.ssd binds
parameter files to components, and a scenario file (ssp/scenario_NAME.ssv)
overrides ``COMPONENT.VARIABLE`` values on top. The monolithic reference takes
them through the core's rules (``cosim.ssp.parameters``: the precedence order,
the scenario lookup, the typing and the units), the very rules the master
applies to the FMUs, so both run the same experiment.
"""
from __future__ import annotations

from pathlib import Path

from ...cosim.errors import UserError
from ...cosim.ssp.parameters import add_scenario, declared_values
from ...cosim.ssp.reader import read_system
from ..parameters import plain_values, project_ssp_dir

SCENARIOS = ("undisturbed", "friction", "ee_force", "combined")
SYSTEM_FILE = "LambdaRobot.ssd"


def controller_param(controller: str) -> str:
    """``--controller C`` as the --param it stands for."""
    from ..control.kinds import KINDS  # the list alone: the control laws stay unimported

    if controller not in KINDS:
        raise UserError(f"unknown controller '{controller}' (choose from {', '.join(KINDS)})")
    return f"controller.controller={controller}"


def component_parameters(scenario: str, controller: str | None = None, overrides=(),
                         ssp_dir: Path | None = None) -> dict[str, dict]:
    """Parameters of plant, friction, load and controller for a scenario."""
    texts = ([controller_param(controller)] if controller is not None else []) + list(overrides)
    with read_system((ssp_dir or project_ssp_dir()) / SYSTEM_FILE) as system:
        add_scenario(system, scenario)
        values, _ = declared_values(system, texts)
    try:
        return {name: plain_values(component) for name, component in values.items()}
    except UserError as exc:  # the model takes finite numbers only
        raise UserError(f"{ssp_dir or project_ssp_dir()}: {exc}") from None
