"""A run's output folder: claimed by one live run, checked before the run starts, written so
that what is on disk always says how far the run got.

- ``OutputDir.claim`` creates the folder, proves it writable and takes an
  exclusive lock on ``OUT/.lock`` (an advisory ``flock``, released by the
  kernel when the process ends, however it ends), so a second run on the same
  folder is refused with one line instead of interleaving its rows.
- ``ResultFile`` is ``result.csv`` written while the run goes: the header at
  once, then rows appended and flushed in chunks (the recorder decides when),
  so a process that is killed or crashes keeps everything up to its last chunk.
- ``write_summary`` replaces ``summary.json`` atomically (a temporary file,
  fsync, rename): a reader sees the old summary or the new one, never half of
  one. A run writes one with ``"completed": false`` when it starts and the
  final one when it ends. The first needs to outlive only the process (a kill,
  a crash), as the rows do, so it is renamed into place without the fsync that
  costs a loaded disk milliseconds; the final one is on the disk before it is
  renamed.
"""
from __future__ import annotations

import errno
import json
import os
import tempfile
from pathlib import Path

import numpy as np

from ..errors import UserError

LOCK_NAME = ".lock"
RESULT_NAME = "result.csv"
SUMMARY_NAME = "summary.json"


class OutputDir:
    """The folder of one run, held by this process until ``release``."""

    def __init__(self, path: Path, fd: int):
        self.path = path
        self._fd = fd

    @classmethod
    def claim(cls, path: str | Path) -> "OutputDir":
        """Create and lock ``path``; one-line UserError when it cannot be written or another run holds it."""
        import fcntl

        path = Path(path)
        try:
            path.mkdir(parents=True, exist_ok=True)
            fd = os.open(path / LOCK_NAME, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise UserError(f"cannot write results to {path}: {exc.strerror or exc}") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            os.close(fd)
            if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                holder = _read_holder(path / LOCK_NAME)
                raise UserError(f"{path} is in use by another run{holder}; choose another --out") from None
            raise UserError(f"cannot lock {path}: {exc.strerror or exc}") from None
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        try:  # writable for real: the lock file may exist in a folder we cannot write any more
            probe = tempfile.NamedTemporaryFile(dir=path, prefix=".probe-", delete=True)
            probe.close()
        except OSError as exc:
            os.close(fd)
            raise UserError(f"cannot write results to {path}: {exc.strerror or exc}") from None
        return cls(path, fd)

    def release(self) -> None:
        if self._fd >= 0:
            try:
                os.ftruncate(self._fd, 0)
            except OSError:
                pass
            os.close(self._fd)  # closing the last descriptor releases the flock
            self._fd = -1


def _read_holder(lock: Path) -> str:
    try:
        pid = lock.read_text().strip()
    except OSError:
        return ""
    return f" (process {pid})" if pid.isdigit() else ""


class ResultFile:
    """``result.csv``: a header row, then rows appended in chunks, each chunk flushed to the kernel."""

    def __init__(self, path: Path, names: list[str]):
        self.path = path
        self.rows = 0
        try:
            self._file = open(path, "w", encoding="ascii", newline="\n")
            self._file.write(",".join(names) + "\n")
            self._file.flush()
        except OSError as exc:
            raise UserError(f"cannot write {path}: {exc.strerror or exc}") from None

    def append(self, data: np.ndarray) -> None:
        """Write and flush ``data`` (rows x columns), formatted as ``np.savetxt(fmt='%.17g')`` does.

        All or nothing: when the write fails (a full disk), the file is cut back
        to its last whole chunk, so it never ends in half a row."""
        if not len(data):
            return
        data = np.asarray(data)
        if data.ndim == 1:  # a column, as savetxt takes it
            data = data.reshape(-1, 1)
        # One formatting of the whole chunk: savetxt's text, without its Python work per row.
        row = ",".join(["%.17g"] * data.shape[1]) + "\n"
        text = row * len(data) % tuple(data.ravel().tolist())
        end = self._file.tell()
        try:
            self._file.write(text)
            self._file.flush()
        except OSError as exc:
            self._cut_back(end)
            raise UserError(f"cannot write {self.path}: {exc.strerror or exc}") from None
        self.rows += len(data)

    def _cut_back(self, size: int) -> None:
        try:
            self._file.close()  # what it still buffers fails to write again, and is dropped
        except OSError:
            pass
        try:
            self._file = open(self.path, "r+", encoding="ascii", newline="\n")
            self._file.truncate(size)
            self._file.seek(size)
        except OSError:
            pass

    def close(self) -> None:
        if not self._file.closed:
            try:
                self._file.close()
            except OSError:
                pass


def write_summary(out_dir: str | Path, summary: dict, *, durable: bool = True) -> None:
    """Replace ``summary.json`` atomically; UserError with one line on failure. ``durable``: its
    bytes are on the disk (fsync) before it replaces the old one, not only in the kernel's cache."""
    out = Path(out_dir)
    try:
        fd, tmp = tempfile.mkstemp(dir=out, prefix=".summary-", suffix=".json")
        try:
            with os.fdopen(fd, "w") as handle:
                handle.write(json.dumps(summary, indent=2, default=_json_default) + "\n")
                handle.flush()
                if durable:
                    os.fsync(handle.fileno())
            os.replace(tmp, out / SUMMARY_NAME)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
    except OSError as exc:
        raise UserError(f"cannot write {out / SUMMARY_NAME}: {exc.strerror or exc}") from None


def write_results(out_dir: str | Path, names: list[str], data: np.ndarray, summary: dict) -> None:
    """A whole run's ``result.csv`` and ``summary.json`` at once (the monolithic reference's files),
    written as a streamed run writes them; UserError when the folder cannot be written."""
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"cannot write results to {out}: {exc.strerror or exc}") from None
    result = ResultFile(out / RESULT_NAME, names)
    try:
        result.append(data)
    finally:
        result.close()
    write_summary(out, summary)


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
