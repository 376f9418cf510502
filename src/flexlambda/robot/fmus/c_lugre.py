"""Build the C LuGre friction FMU (fmus/c/LuGreFriction) into a ready-to-run FMU.

The source FMU (modelDescription.xml + sources/) is zipped together with a
platform binary compiled by fmpy's CMake project. The result is cached: a
stamp next to the FMU holds the hash of the sources, and an FMU whose stamp
matches is returned as it is.
"""
from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

from ...cosim.errors import UserError
from ...cosim.fmu.archive import zip_folder

MODEL_IDENTIFIER = "LuGreFriction"


def default_source_dir() -> Path:
    """The source FMU in the project's fmus/c/ (project.py finds it, checked out or installed)."""
    from ..project import fmus_dir

    return fmus_dir() / "c" / MODEL_IDENTIFIER


def _source_files(source_dir: Path) -> list[Path]:
    files = [source_dir / "modelDescription.xml"]
    files += sorted(path for path in (source_dir / "sources").rglob("*") if path.is_file())
    missing = [str(path) for path in files if not path.is_file()]
    if missing or len(files) == 1:
        raise UserError(f"C LuGre FMU: sources not found in {source_dir}")
    return files


def source_digest(source_dir: Path | None = None) -> str:
    """Hash of the FMU's files (names and contents) and of the platform it is built for."""
    import fmpy

    source_dir = Path(source_dir) if source_dir is not None else default_source_dir()

    digest = hashlib.sha256(f"{fmpy.platform} {fmpy.__version__}\n".encode())
    for path in _source_files(source_dir):
        digest.update(path.relative_to(source_dir).as_posix().encode() + b"\0")
        digest.update(path.read_bytes() + b"\0")
    return digest.hexdigest()


def _compile(unzipdir: Path, build_dir: Path) -> None:
    """Compile the platform binary into unzipdir/binaries with fmpy's CMake project, quietly."""
    import fmpy
    from fmpy.build import create_cmake_settings

    build_dir.mkdir(parents=True, exist_ok=True)
    # exp/expm1 come from libm: link it explicitly (at the end of the link line, where
    # --as-needed keeps it), so that the library loads in hosts that have not loaded libm.
    options = {} if fmpy.system == "windows" else {"CMAKE_C_STANDARD_LIBRARIES:STRING": "-lm"}
    create_cmake_settings(unzipdir, build_dir, cmake_options=options)
    cmake_project = Path(fmpy.__file__).parent / "c-code"
    for command in (["cmake", "-S", str(cmake_project), "-B", str(build_dir)],
                    ["cmake", "--build", str(build_dir), "--target", "install", "--config", "Release"]):
        try:
            result = subprocess.run(command, capture_output=True, text=True)
        except FileNotFoundError:
            raise UserError("C LuGre FMU: cmake is not installed") from None
        if result.returncode != 0:
            tail = (result.stdout + result.stderr).strip().splitlines()[-15:]
            raise UserError("C LuGre FMU: compilation failed: " + " | ".join(tail))


def build_c_lugre_fmu(out_dir: str | Path, source_dir: str | Path | None = None) -> Path:
    """``out_dir/LuGreFriction.fmu`` with sources and a binary for this platform (cached by source hash)."""
    out_dir = Path(out_dir).resolve()  # CMake runs elsewhere: a relative folder would not be found
    source_dir = Path(source_dir) if source_dir is not None else default_source_dir()
    out_dir.mkdir(parents=True, exist_ok=True)
    fmu = out_dir / f"{MODEL_IDENTIFIER}.fmu"
    stamp = out_dir / f"{MODEL_IDENTIFIER}.fmu.sha256"
    digest = source_digest(source_dir)
    if fmu.is_file() and stamp.is_file() and stamp.read_text().strip() == digest:
        return fmu
    with tempfile.TemporaryDirectory(dir=out_dir, prefix=".build-") as tmp:
        unzipdir = Path(tmp) / "fmu"
        for path in _source_files(source_dir):
            target = unzipdir / path.relative_to(source_dir)
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(path, target)
        _compile(unzipdir, Path(tmp) / "build")
        archive = zip_folder(unzipdir, Path(tmp) / fmu.name)
        os.replace(archive, fmu)  # atomic: a reader never sees a half-written FMU
    stamp.write_text(digest + "\n")
    return fmu
