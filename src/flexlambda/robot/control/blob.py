"""The controller's ahead-computed data as one binary blob (its layout: model/kernel/robot_blocks.h).

What the design computes in Python (the feedforward tables sampled at the
controller's instants, the hold corrections, the path and desired rows, the
Kalman gain, Kee^-1, the gauges, the kernel's model vector) travels to the C
controller in this one form: the Python controllers hand it to the kernel
in memory, the native Controller FMU ships it in its resources. Sections are
named float64 matrices, little-endian, after a magic and a version.
"""
from __future__ import annotations

import struct
from pathlib import Path
from typing import Mapping

import numpy as np

MAGIC = b"LRBLOB1\0"
VERSION = 1
_NAME = 16  # bytes of a section's name
_HEADER = struct.Struct("<8sII")
_SECTION = struct.Struct(f"<{_NAME}sII")


def write_blob(sections: Mapping[str, np.ndarray]) -> bytes:
    """The blob of ``{name: matrix}`` (1-D arrays are one row), in the mapping's order."""
    parts = [_HEADER.pack(MAGIC, VERSION, len(sections))]
    for name, value in sections.items():
        raw = name.encode("ascii")
        if not 0 < len(raw) < _NAME:
            raise ValueError(f"blob section name {name!r}: 1 to {_NAME - 1} ASCII characters")
        data = np.asarray(value, dtype="<f8")
        data = data.reshape(1, -1) if data.ndim < 2 else data
        if data.ndim != 2:
            raise ValueError(f"blob section {name!r}: a matrix, got shape {data.shape}")
        parts.append(_SECTION.pack(raw, *data.shape))
        parts.append(np.ascontiguousarray(data).tobytes())
    return b"".join(parts)


def read_blob(data: bytes) -> dict[str, np.ndarray]:
    """The sections of a blob (copies), for checks and inspection."""
    if len(data) < _HEADER.size:
        raise ValueError("not a controller blob: too short")
    magic, version, count = _HEADER.unpack_from(data)
    if magic != MAGIC or version != VERSION:
        raise ValueError(f"not a controller blob of version {VERSION} (magic {magic!r}, version {version})")
    sections, at = {}, _HEADER.size
    for _ in range(count):
        raw, rows, cols = _SECTION.unpack_from(data, at)
        at += _SECTION.size
        end = at + 8 * rows * cols
        if end > len(data):
            raise ValueError("controller blob truncated")
        sections[raw.rstrip(b"\0").decode("ascii")] = np.frombuffer(data[at:end], "<f8").reshape(rows, cols).copy()
        at = end
    return sections


def aligned(data: bytes) -> np.ndarray:
    """The blob in an 8-byte aligned buffer the kernel can keep pointers into."""
    buffer = np.zeros((len(data) + 7) // 8, dtype=np.float64)
    buffer.view(np.uint8)[: len(data)] = np.frombuffer(data, np.uint8)
    return buffer


def save_blob(data: bytes, path: Path) -> None:
    """Write a blob file (the native FMU's resource)."""
    Path(path).write_bytes(data)
