"""Zipping an extracted FMU (or any folder) back into an archive."""
from __future__ import annotations

import zipfile
from pathlib import Path


def zip_folder(folder: str | Path, archive: str | Path) -> Path:
    """Write every file below ``folder`` into ``archive`` with paths relative to it, in a stable order."""
    folder, archive = Path(folder), Path(archive)
    with zipfile.ZipFile(archive, "w", zipfile.ZIP_DEFLATED) as zf:
        for path in sorted(folder.rglob("*")):
            if path.is_file():
                zf.write(path, path.relative_to(folder).as_posix())
    return archive
