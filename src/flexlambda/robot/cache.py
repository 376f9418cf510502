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


def cached_arrays(path: Path | None, compute: Callable[[], dict]) -> dict:
    """The arrays stored in ``path`` (an .npz named by a key of everything they depend on), else
    ``compute()``'s, stored there for the next process; ``path`` None: computed, not stored.

    A file that cannot be read (cut short, not an archive) is computed anew; one that cannot
    be written (a read-only cache) is not an error. The file is written under another name
    and renamed into place, so a concurrent reader sees all of it or nothing.
    """
    import zipfile

    import numpy as np

    if path is not None:
        try:
            with np.load(path) as data:
                return {name: data[name] for name in data.files}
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
