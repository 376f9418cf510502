"""The user's cache of built systems and computed tables: ``$FLEXLAMBDA_CACHE``, else ``~/.cache/flexlambda``.

A module of its own, with nothing but the standard library at import: the
controller's feedforward and the plant's modal reduction (which travel inside
the FMUs) keep their results here, and must not bring the build machinery of
``project`` into the FMUs with them.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Callable

CACHE_ENV = "FLEXLAMBDA_CACHE"


def cache_dir() -> Path:
    """The user's cache of built systems and computed tables."""
    return Path(os.environ.get(CACHE_ENV, Path.home() / ".cache" / "flexlambda"))


def user_cache_file(name: str) -> Path | None:
    """``name`` in the user's cache, or None in a process without a home folder (what runs there, an FMU
    in a service, computes instead of failing)."""
    try:
        return cache_dir() / name
    except RuntimeError:  # Path.home(): no HOME and no password entry
        return None


_read: dict[Path, tuple[tuple, dict]] = {}  # path -> (its stamp when read, its arrays), the latest last
_READ_KEPT = 8


def _stamp(path: Path) -> tuple:
    """What tells a file from the one that was there before: os.replace gives a new inode and time."""
    st = os.stat(path)
    return st.st_ino, st.st_mtime_ns, st.st_size


def cached_arrays(path: Path | None, compute: Callable[[], dict]) -> dict:
    """The arrays stored in ``path`` (an .npz named by a key of everything they depend on), else
    ``compute()``'s, stored there for the next process; ``path`` None: computed, not stored.

    A file that cannot be read (cut short, not an archive) is computed anew; one that cannot
    be written (a read-only cache) is not an error. A process reads each file once and hands out
    copies, until the file changes. The file is written under another name
    and renamed into place, so a concurrent reader sees all of it or nothing.
    """
    import zipfile

    import numpy as np

    if path is not None:
        try:
            stamp = _stamp(path)
            kept = _read.pop(path, None)
            if kept is None or kept[0] != stamp:  # a warm process reads a file once, until it changes
                with np.load(path) as data:
                    kept = stamp, {name: data[name] for name in data.files}
            _read[path] = kept  # the most recent last
            while len(_read) > _READ_KEPT:  # a sweep over designs reads a new file per point
                del _read[next(iter(_read))]
            return {name: array.copy() for name, array in kept[1].items()}  # the caller's to change
        except (OSError, ValueError, EOFError, zipfile.BadZipFile):
            pass  # missing or unreadable: computed below
    arrays = compute()
    if path is not None:
        tmp = path.with_suffix(f".tmp{os.getpid()}.npz")
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            np.savez(tmp, **arrays)
            os.replace(tmp, path)
        except OSError:
            tmp.unlink(missing_ok=True)
    return arrays
