"""Recording: chosen outputs at every communication step into a preallocated buffer, then
``result.csv`` and ``summary.json``.

A caller shapes the files through a ``ColumnProfile``: it may rename columns,
add derived ones (computed on the whole buffer with numpy) and add summary
metrics. The default profile keeps every recorded output as
``COMPONENT.VARIABLE``.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Protocol

import numpy as np

from ..limits import check


class ColumnProfile(Protocol):
    def columns(self, names: list[str], data: np.ndarray) -> tuple[list[str], np.ndarray]:
        """The columns to write (``names[0]`` is ``time``)."""

    def metrics(self, names: list[str], data: np.ndarray) -> dict:
        """Extra summary entries computed from the written columns."""


class KeepAll:
    """The default profile: every recorded output as COMPONENT.VARIABLE, no extra metrics."""

    def columns(self, names, data):
        return names, data

    def metrics(self, names, data):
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
        check("record_bytes", rows * len(self.names) * 8, f"{rows} rows of {len(self.names)} columns")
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
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    header = ",".join(names)
    np.savetxt(out / "result.csv", data, delimiter=",", header=header, comments="", fmt="%.17g")
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=_json_default) + "\n")


def _json_default(value):
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"not JSON serializable: {type(value).__name__}")
