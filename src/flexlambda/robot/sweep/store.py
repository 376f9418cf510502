"""Finished runs on disk: one small JSON file per run, and the table of a sweep.

``DIR/runs/<run id>.json`` is written the moment a run's row arrives (a
temporary file, fsync, then an atomic rename), so a sweep that is interrupted
— Ctrl-C, a lost client, a power cut — keeps every row it had and the same
command resumes it. ``DIR/runs.csv`` is the table of the sweep's runs in plan
order, rewritten at the end.
"""
from __future__ import annotations

import csv
import json
import math
import os
from pathlib import Path

from ...cosim.errors import UserError
from .runs import METRICS

# Columns around the varied parameters, in table order.
LEADING = ("run_id", "sample", "controller")
TRAILING = ("status", *METRICS, "steps", "wall_time_s", "cpu_time_s", "worker", "reason")


class RunStore:
    def __init__(self, out: str | Path):
        self.out = Path(out)
        self.folder = self.out / "runs"

    def create(self) -> None:
        """Make the folders (only once a sweep is about to write: bad input leaves nothing behind)."""
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise UserError(f"--out {self.out}: cannot create the output folder ({exc.strerror})") from None

    def path(self, run_id: str) -> Path:
        return self.folder / f"{run_id}.json"

    def load(self, run_id: str) -> dict | None:
        """The stored row of a run, None when it has not finished (or its file is damaged)."""
        try:
            with open(self.path(run_id), encoding="utf-8") as handle:
                row = json.load(handle)
        except (OSError, ValueError):
            return None
        return row if row.get("run_id") == run_id else None

    def write(self, row: dict) -> None:
        target = self.path(row["run_id"])
        temporary = target.with_suffix(".json.tmp")
        with open(temporary, "w", encoding="utf-8") as handle:
            json.dump(row, handle)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(temporary, target)


def columns_for(parameter_names: list[str]) -> list[str]:
    return [*LEADING, *parameter_names, *TRAILING]


def write_table(path: str | Path, rows: list[dict], parameter_names: list[str]) -> Path:
    path = Path(path)
    names = columns_for(parameter_names)
    temporary = path.with_suffix(".csv.tmp")
    with open(temporary, "w", newline="", encoding="utf-8") as handle:
        writer = csv.DictWriter(handle, fieldnames=names, extrasaction="ignore")
        writer.writeheader()
        for row in rows:
            # repr keeps every digit, so the table holds the runs' exact numbers.
            writer.writerow({k: (repr(v) if isinstance(v, float) else ("" if v is None else v))
                             for k, v in row.items()})
    os.replace(temporary, path)
    return path


def read_table(path: str | Path) -> list[dict]:
    """The rows of a runs.csv with numbers as numbers (NaN for a metric a run has not)."""
    with open(path, newline="", encoding="utf-8") as handle:
        rows = list(csv.DictReader(handle))
    text_columns = {"run_id", "controller", "status", "worker", "reason"}
    for row in rows:
        for key, value in row.items():
            if key in text_columns:
                continue
            row[key] = int(value) if key in ("sample", "steps") else (float(value) if value != "" else math.nan)
    return rows
