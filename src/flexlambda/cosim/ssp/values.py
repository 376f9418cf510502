"""Parameter values as plain ``{name: value}`` dicts, checked for what a model can take."""
from __future__ import annotations

import math
from pathlib import Path

from ..errors import UserError
from .reader import read_parameter_set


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
