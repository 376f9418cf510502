"""The user's cache of built systems and feedforward tables: ``$FLEXLAMBDA_CACHE``, else ``~/.cache/flexlambda``.

A module of its own, with nothing but the standard library: the controller's
feedforward (which travels inside the FMUs) needs the folder, and must not
bring the build machinery of ``project`` into the FMUs with it.
"""
from __future__ import annotations

import os
from pathlib import Path

CACHE_ENV = "FLEXLAMBDA_CACHE"


def cache_dir() -> Path:
    """The user's cache of built systems and feedforward tables."""
    return Path(os.environ.get(CACHE_ENV, Path.home() / ".cache" / "flexlambda"))
