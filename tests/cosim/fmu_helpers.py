"""Helpers for the FMU tests: build toy FMUs, run code in a Python without flexlambda."""
from __future__ import annotations

import subprocess
import sys
import sysconfig
import textwrap
from pathlib import Path

SLAVES = Path(__file__).parent / "slaves"

# `-I -S`: no user site, no cwd on the path, and no site-packages processing at
# all, so the editable install's .pth (which puts src/ on sys.path) never runs.
# The child then adds the venv's site-packages as a plain directory: numpy,
# scipy, fmpy and pythonfmu import, flexlambda does not.
_PRELUDE = f"""
import sys
sys.path.append({sysconfig.get_paths()["purelib"]!r})
import importlib.util
assert importlib.util.find_spec("flexlambda") is None, "flexlambda is importable in the isolated child"
"""


def run_isolated(code: str, *args: str, timeout: float = 60) -> subprocess.CompletedProcess:
    """Run ``code`` in a fresh interpreter that cannot import flexlambda."""
    script = _PRELUDE + textwrap.dedent(code)
    return subprocess.run([sys.executable, "-I", "-S", "-c", script, *args], capture_output=True,
                          text=True, timeout=timeout)


def edited_model_description(source: Path, target: Path, old: bytes, new: bytes) -> Path:
    """``source`` copied to ``target`` with the first ``old`` of its modelDescription.xml made ``new``."""
    import zipfile

    with zipfile.ZipFile(source) as zin, zipfile.ZipFile(target, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item)
            if item.filename == "modelDescription.xml":
                assert old in data, f"{source}: no {old!r} in its modelDescription.xml"
                data = data.replace(old, new, 1)
            zout.writestr(item, data)
    return target
