"""A host that is not a Python process: tests/data/c_host/fmi2_host.c, compiled with the system cc.

``CHost.run(fmu_dir, ...)`` runs it on an extracted FMU with exactly the
environment given (an empty one by default), bounded in time.
"""
from __future__ import annotations

import hashlib
import os
import re
import shutil
import subprocess
import zipfile
from dataclasses import dataclass
from pathlib import Path

SOURCE = Path(__file__).resolve().parents[1] / "data" / "c_host" / "fmi2_host.c"


@dataclass
class HostRun:
    returncode: int
    stdout: str
    stderr: str

    def values(self) -> dict[int, float]:
        return {int(vr): float(v) for vr, v in re.findall(r"^y (\d+) (\S+)$", self.stdout, re.MULTILINE)}


class CHost:
    def __init__(self, executable: Path):
        self.executable = executable

    @classmethod
    def compile(cls, cache_dir: Path) -> CHost:
        """The host compiled once per content of its source into ``cache_dir`` (pytest's cache: the
        xdist workers and later runs share it; written whole, then renamed)."""
        cc = shutil.which("cc") or shutil.which("gcc")
        if cc is None:
            import pytest
            pytest.skip("no C compiler (cc) for the test host")
        executable = cache_dir / f"fmi2_host-{hashlib.sha256(SOURCE.read_bytes()).hexdigest()[:12]}"
        if not executable.is_file():
            partial = executable.with_name(f"{executable.name}.{os.getpid()}")
            subprocess.run([cc, "-O1", "-std=c99", "-o", str(partial), str(SOURCE), "-ldl"], check=True,
                           capture_output=True, timeout=120)
            partial.rename(executable)
        return cls(executable)

    def run(self, fmu_dir: Path, *, steps: int = 10, step: float = 0.1, vrs=(), env: dict | None = None,
            binary: str | None = None, timeout: float = 120) -> HostRun:
        """Instantiate, step ``steps`` times, read ``vrs``, free, unload, exit; ``binary`` overrides the
        file loaded (default binaries/linux64/MODEL.so)."""
        description = (fmu_dir / "modelDescription.xml").read_text()
        guid = re.search(r'guid="([^"]+)"', description).group(1)
        model = re.search(r'<CoSimulation[^>]*modelIdentifier="([^"]+)"', description).group(1)
        path = fmu_dir / "binaries" / "linux64" / (binary or f"{model}.so")
        result = subprocess.run([str(self.executable), str(path), (fmu_dir / "resources").as_uri(), guid,
                                 str(steps), repr(step), *map(str, vrs)], env=env or {}, capture_output=True,
                                text=True, timeout=timeout, check=False)
        return HostRun(result.returncode, result.stdout, result.stderr)


def extract(fmu: Path, out_dir: Path) -> Path:
    out_dir.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(fmu) as archive:
        archive.extractall(out_dir)
    return out_dir
