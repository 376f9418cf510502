"""Where the project's parameter sets live, read as plain dicts.

The defaults are not in code: they are the SSP parameter files in ``ssp/``
(the robot's parameters, the disturbances, the controller, the gains, one per
scenario). project.py finds them; the core's SSP reader parses them.
"""
from __future__ import annotations

from ..cosim.errors import UserError
from ..cosim.ssp.values import plain_values, read_ssv
from .project import ssp_dir as project_ssp_dir

__all__ = ["load_parameter_set", "plain_values", "project_ssp_dir", "read_ssv"]


def load_parameter_set(name: str) -> dict:
    """A parameter set of the project by name, e.g. ``load_parameter_set('robot')``."""
    path = project_ssp_dir() / f"{name}.ssv"
    if not path.is_file():
        raise UserError(f"no parameter set '{name}' ({path} does not exist)")
    return read_ssv(path)
