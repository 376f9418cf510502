"""Recording: chosen outputs at every communication step into a preallocated buffer, then
``result.csv`` and ``summary.json``.

A caller shapes the files through a ``ColumnProfile`` it passes to the run: it
may choose the outputs to record, rename columns, add derived ones (computed
on the whole buffer with numpy) and add summary metrics. The default profile
keeps every connected output as ``COMPONENT.VARIABLE``.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from ..errors import UserError


class ColumnProfile(Protocol):
    def record(self, spec) -> list[str] | None:
        """The COMPONENT.VARIABLE outputs to record of this SystemStructure (None: every connected one)."""

    def columns(self, names: list[str], data: np.ndarray) -> tuple[list[str], np.ndarray]:
        """The columns to write (``names[0]`` is ``time``)."""

    def metrics(self, names: list[str], data: np.ndarray, parameters: dict[str, dict[str, Any]]) -> dict:
        """Extra summary entries computed from the written columns and the values each component was given."""


class KeepAll:
    """The default profile: every connected output as COMPONENT.VARIABLE, no extra metrics."""

    def record(self, spec):
        return None

    def columns(self, names, data):
        return names, data

    def metrics(self, names, data, parameters):
        return {}


class Recorder:
    """Copies ``y[index]`` into row ``row`` of a (rows x columns) buffer at every step."""

    def __init__(self, output_names: list[str], rows: int, variables: list[str] | None = None):
        chosen = variables if variables is not None else output_names
        missing = [v for v in chosen if v not in output_names]
        if missing:
            raise KeyError(f"not read by the system: {', '.join(missing)}")
        self.names = ["time", *chosen]
        self.index = np.array([output_names.index(v) for v in chosen], dtype=np.intp)
        self.buffer = np.full((rows, len(self.names)), np.nan)
        self.rows = 0

    def record(self, row: int, time: float, y: np.ndarray) -> None:
        line = self.buffer[row]
        line[0] = time
        line[1:] = y[self.index]
        self.rows = row + 1

    # The compiled step loop writes rows itself: into ``buffer``, columns time + y[index].
    def native_target(self) -> tuple[np.ndarray, np.ndarray]:
        return self.buffer, self.index

    def native_recorded(self, rows: int) -> None:
        self.rows = rows

    @property
    def data(self) -> np.ndarray:
        return self.buffer[:self.rows]


def write_results(out_dir: str | Path, names: list[str], data: np.ndarray, summary: dict) -> None:
    """``result.csv`` (a header of ``names``, one row per recorded step, every digit of each
    float) and ``summary.json`` in ``out_dir``; UserError when the folder cannot be written."""
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
        np.savetxt(out / "result.csv", data, delimiter=",", header=",".join(names), comments="", fmt="%.17g")
        (out / "summary.json").write_text(json.dumps(summary, indent=2, default=_json_default) + "\n")
    except OSError as exc:
        raise UserError(f"cannot write results to {out}: {exc}") from None


def as_table(columns: dict) -> tuple[list[str], np.ndarray]:
    """Equal-length columns ``{name: values}`` as (names, rows x columns data) for write_results."""
    names = list(columns)
    return names, np.column_stack([np.asarray(columns[n], float) for n in names])


def _json_default(value):
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"not JSON serializable: {type(value).__name__}")
