"""Where the project's own files are: the SSP sources, the FMU adapters, the built system.

The robot application's defaults (the system ``flexlambda run`` runs without
``--ssp``, the parameter sets, the adapters ``flexlambda build`` builds) are
found here and nowhere else.
"""
from __future__ import annotations

from pathlib import Path

from .parameters import project_ssp_dir

ROOT = Path(__file__).resolve().parents[3]
SYSTEM_FILE = "LambdaRobot.ssd"
ARCHIVE = "LambdaRobot.ssp"


def ssp_dir() -> Path:
    """The folder of LambdaRobot.ssd and the parameter sets (*.ssv)."""
    return project_ssp_dir()


def fmus_dir() -> Path:
    """The folder of the FMU adapters (Controller.py, ...) and the C sources (c/)."""
    return ROOT / "fmus"


def default_system() -> Path:
    """The project's own system: the built archive if there is one, else the SSP sources."""
    built = ROOT / "build" / ARCHIVE
    return built if built.is_file() else ssp_dir()
