"""Where the project's parameter sets live, and reading them as plain dicts.

The defaults are not in code: they are the SSP parameter files in ``ssp/``
(the robot's parameters, the disturbances, the controller, the gains, one per
scenario). This module gives the library ``{name: value}`` views of them;
the SSP reader (ssp/reader.py) does the parsing.
"""
from __future__ import annotations

import math
import os
from pathlib import Path

from .errors import UserError
from .ssp.reader import read_parameter_set


def project_ssp_dir() -> Path:
    """The project's ``ssp/`` folder (override with FLEXLAMBDA_SSP_DIR)."""
    env = os.environ.get("FLEXLAMBDA_SSP_DIR")
    if env:
        return Path(env)
    for parent in Path(__file__).resolve().parents:
        candidate = parent / "ssp"
        if (candidate / "robot.ssv").is_file():
            return candidate
    raise UserError("cannot find the project's ssp/ folder (set FLEXLAMBDA_SSP_DIR)")


def plain_values(values: dict) -> dict:
    """``{name: value}`` of reader ParameterValues; a non-finite Real is refused."""
    out = {}
    for name, pv in values.items():
        value = getattr(pv, "value", pv)
        if isinstance(value, float) and not math.isfinite(value):
            raise UserError(f"parameter '{name}' is not a finite number ({value})")
        out[name] = value
    return out


def read_ssv(path: str | Path) -> dict:
    """An .ssv parameter set as ``{name: value}``."""
    values = read_parameter_set(path)
    try:
        return plain_values(values)
    except UserError as exc:
        raise UserError(f"{path}: {exc}") from None


def load_parameter_set(name: str) -> dict:
    """A parameter set of the project by name, e.g. ``load_parameter_set('robot')``."""
    path = project_ssp_dir() / f"{name}.ssv"
    if not path.is_file():
        raise UserError(f"no parameter set '{name}' ({path} does not exist)")
    return read_ssv(path)
