"""Recording: the chosen outputs at every communication step, handed on in chunks while the run goes.

A caller shapes the files through a ``ColumnProfile`` it passes to the run: it
may choose the outputs to record, rename columns, add derived ones (computed
row by row with numpy, so a chunk at a time gives the same values as the whole
run at once) and add summary metrics (computed on the whole run's columns at
the end). The default profile keeps every connected output as
``COMPONENT.VARIABLE``. Where the rows go on disk: ``output``.
"""
from __future__ import annotations

import threading
import time
from typing import Any, Callable, Protocol

import numpy as np

from ..limits import check


class ColumnProfile(Protocol):
    def record(self, spec) -> list[str] | None:
        """The COMPONENT.VARIABLE outputs to record of this SystemStructure (None: every connected one)."""

    def columns(self, names: list[str], data: np.ndarray) -> tuple[list[str], np.ndarray]:
        """The columns to write (``names[0]`` is ``time``)."""

    def metrics(self, names: list[str], data: np.ndarray, parameters: dict[str, dict[str, Any]]) -> dict:
        """Extra summary entries computed from the written columns and the values each component was given."""

    metric_columns: tuple[str, ...] | None
    """The written columns ``metrics`` reads (None: it reads none), so a run that keeps no rows in memory
    reads back only those from its result.csv."""


class KeepAll:
    """The default profile: every connected output as COMPONENT.VARIABLE, no extra metrics."""

    metric_columns = None

    def record(self, spec):
        return None

    def columns(self, names, data):
        return names, data

    def metrics(self, names, data, parameters):
        return {}


class Recorder:
    """The chosen outputs at every communication step, in chunks handed on as they fill.

    Rows are held in a buffer of ``capacity`` rows (a chunk); when it is full,
    when ``wall_flush`` seconds of wall time have passed since the last hand-on,
    and at the end, the rows go through the profile's ``columns`` to ``sink``
    (``result.csv`` as it is written) and, with ``keep``, into memory for the
    run's Result. So a run writes its rows while it goes, and without ``keep``
    its memory does not grow with its length. ``row`` counts from the start of
    the run: row 0 is the start time, row n the time after step n.
    """

    def __init__(self, output_names: list[str], variables: list[str] | None = None, *, capacity: int,
                 profile=None, sink=None, keep: bool = True, wall_flush: float = 1.0,
                 on_flush: Callable[[float], None] | None = None, expected_rows: int | None = None):
        chosen = variables if variables is not None else output_names
        missing = [v for v in chosen if v not in output_names]
        if missing:
            raise KeyError(f"not read by the system: {', '.join(missing)}")
        self.names = ["time", *chosen]
        self.index = np.array([output_names.index(v) for v in chosen], dtype=np.intp)
        self.capacity = max(1, int(capacity))
        held = expected_rows if keep and expected_rows is not None else self.capacity  # rows in memory at once
        check("record_bytes", held * len(self.names) * 8, f"{held} rows of {len(self.names)} columns")
        self.buffer = np.full((self.capacity, len(self.names)), np.nan)
        self.profile = profile or KeepAll()
        self.sink, self.keep, self.on_flush = sink, keep, on_flush
        self.written_names, _ = self.profile.columns(self.names, self.buffer[:0])
        self._kept: list[np.ndarray] = []
        self._base = 0  # the row number of buffer[0]
        self.rows = 0  # rows recorded (handed on or in the buffer)
        self.first_time = self.last_time = 0.0  # of the rows handed on
        self._wall_flush = wall_flush
        self._last_flush = time.monotonic()
        self._lock = threading.Lock()  # a watchdog thread may flush while the loop is stuck

    def record(self, row: int, time_: float, y: np.ndarray) -> None:
        slot = row - self._base
        if slot >= self.capacity:
            self.flush()
            slot = row - self._base
        line = self.buffer[slot]
        line[0] = time_
        line[1:] = y[self.index]
        self.rows = row + 1
        if slot + 1 == self.capacity or time.monotonic() - self._last_flush > self._wall_flush:
            self.flush()

    # The compiled step loop writes rows itself, into a slice of the buffer: columns time + y[index].
    def native_rows(self, first: int, count: int) -> np.ndarray:
        """Room in the buffer for rows first .. first + count - 1 (count <= capacity)."""
        if first - self._base + count > self.capacity:
            self.flush()
        return self.buffer[first - self._base:first - self._base + count]

    def native_recorded(self, rows: int) -> None:
        self.rows = rows
        if rows - self._base == self.capacity or time.monotonic() - self._last_flush > self._wall_flush:
            self.flush()

    def flush(self) -> None:
        """Hand the buffered rows on (to the sink, and into memory with ``keep``)."""
        with self._lock:
            count = self.rows - self._base
            if count > 0:
                raw = self.buffer[:count]
                if self.sink is not None:
                    self.sink.append(self.profile.columns(self.names, raw)[1])
                if self.keep:
                    self._kept.append(raw.copy())
                if self._base == 0:
                    self.first_time = raw[0, 0]
                self.last_time = raw[-1, 0]
                self._base = self.rows
                if self.on_flush is not None:
                    self.on_flush(float(self.last_time))
            self._last_flush = time.monotonic()

    @property
    def data(self) -> np.ndarray:
        """Every recorded row (raw columns), when kept; call ``flush`` first."""
        if not self.keep:
            raise RuntimeError("the recorder keeps no rows in memory (keep=False)")
        if not self._kept:
            return self.buffer[:0]
        return np.concatenate(self._kept) if len(self._kept) > 1 else self._kept[0]
