"""Where the project's parameter sets live, and reading them as plain dicts.

The defaults are not in code: they are the SSP parameter files in ``ssp/``
(the robot's parameters, the disturbances, the controller, one per scenario).
"""
from __future__ import annotations

import math
import os
from pathlib import Path
import xml.etree.ElementTree as ET

from .errors import UserError

SSV_NS = "{http://ssp-standard.org/SSP1/SystemStructureParameterValues}"


def project_ssp_dir() -> Path:
    """The project's ``ssp/`` folder (override with FLEXLAMBDA_SSP_DIR)."""
    env = os.environ.get("FLEXLAMBDA_SSP_DIR")
    if env:
        return Path(env)
    here = Path(__file__).resolve()
    for parent in here.parents:
        candidate = parent / "ssp"
        if (candidate / "robot.ssv").is_file():
            return candidate
    # Bundled inside an FMU: the parameter files travel in resources/ssp.
    raise UserError("cannot find the project's ssp/ folder (set FLEXLAMBDA_SSP_DIR)")


def read_ssv(path: str | Path) -> dict[str, float | int | bool | str]:
    """Read an SSP 1.0 parameter set into ``{name: value}``; NaN and bad types are refused."""
    path = Path(path)
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise UserError(f"{path}: cannot read parameter set: {exc}") from None
    values: dict[str, float | int | bool | str] = {}
    for par in root.iter(f"{SSV_NS}Parameter"):
        name = par.get("name")
        typed = next(iter(par), None)
        if name is None or typed is None:
            raise UserError(f"{path}: parameter without name or value")
        kind = typed.tag.replace(SSV_NS, "")
        raw = typed.get("value")
        try:
            if kind == "Real":
                value = float(raw)
                if not math.isfinite(value):
                    raise ValueError("not a finite number")
            elif kind in ("Integer", "Enumeration"):
                value = int(raw)
            elif kind == "Boolean":
                if raw not in ("true", "false", "1", "0"):
                    raise ValueError("not a Boolean")
                value = raw in ("true", "1")
            elif kind == "String":
                value = raw
            else:
                raise ValueError(f"unknown type {kind}")
        except (TypeError, ValueError) as exc:
            raise UserError(f"{path}: parameter '{name}': bad {kind} value {raw!r} ({exc})") from None
        values[name] = value
    return values


def load_parameter_set(name: str) -> dict[str, float | int | bool | str]:
    """A parameter set of the project by name, e.g. ``load_parameter_set('robot')``."""
    path = project_ssp_dir() / f"{name}.ssv"
    if not path.is_file():
        raise UserError(f"no parameter set '{name}' ({path} does not exist)")
    return read_ssv(path)
