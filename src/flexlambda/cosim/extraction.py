"""Unpacking the archives we are given (.ssp, .fmu) without trusting them.

An archive is input like any other: it may be corrupt, encrypted, name files
outside the folder it is unpacked into (``../../.bashrc``, an absolute path,
a symbolic link), or expand to far more than the disk holds (a zip bomb).
``check_archive`` refuses all that from the archive's directory, before a byte
is written; ``extract_archive`` then unpacks member by member and counts what
it writes, so even an archive that lies about its sizes stops at the limit.
The limits are ``limits.BOUNDS['archive_bytes']`` and ``['archive_members']``
(FLEXLAMBDA_MAX_ARCHIVE_BYTES, FLEXLAMBDA_MAX_ARCHIVE_MEMBERS).
"""
from __future__ import annotations

import lzma
import shutil
import stat
import zipfile
import zlib
from pathlib import Path, PurePosixPath

from .limits import limit

_CHUNK = 1 << 20


class ArchiveError(ValueError):
    """An archive we refuse to unpack; the message is one line naming it and why."""


def _unsafe_name(name: str) -> bool:
    path = PurePosixPath(name.replace("\\", "/"))
    return (name.startswith(("/", "\\")) or (len(name) > 1 and name[1] == ":") or ".." in path.parts
            or "\0" in name)


def check_archive(path: str | Path) -> list[zipfile.ZipInfo]:
    """The members of a zip archive that is safe to unpack; ArchiveError otherwise."""
    path = Path(path)
    try:
        with zipfile.ZipFile(path) as archive:
            members = archive.infolist()
    except (zipfile.BadZipFile, OSError, EOFError, ValueError) as exc:
        raise ArchiveError(f"{path}: corrupt archive ({exc})") from None
    most = limit("archive_members")
    if len(members) > most:
        raise ArchiveError(f"{path}: {len(members)} files, more than the limit of {most} "
                           "(FLEXLAMBDA_MAX_ARCHIVE_MEMBERS)")
    total = 0
    for member in members:
        if member.flag_bits & 0x1:
            raise ArchiveError(f"{path}: {member.filename} is encrypted; unpack archives without a password only")
        if _unsafe_name(member.filename):
            raise ArchiveError(f"{path}: {member.filename!r} would be written outside the folder it is unpacked to")
        if stat.S_ISLNK(member.external_attr >> 16):
            raise ArchiveError(f"{path}: {member.filename} is a symbolic link; archives may hold files only")
        total += member.file_size
    most = limit("archive_bytes")
    if total > most:
        raise ArchiveError(f"{path}: unpacks to {total} bytes, more than the limit of {most} "
                           "(FLEXLAMBDA_MAX_ARCHIVE_BYTES)")
    return members


def extract_archive(path: str | Path, target: str | Path) -> Path:
    """Unpack ``path`` into the (existing) folder ``target``; ArchiveError, one line, for what cannot be."""
    path, target = Path(path), Path(target)
    members = check_archive(path)
    budget = limit("archive_bytes")
    root = target.resolve()
    try:
        with zipfile.ZipFile(path) as archive:
            for member in members:
                destination = (root / member.filename).resolve()
                if destination != root and root not in destination.parents:
                    raise ArchiveError(f"{path}: {member.filename!r} would be written outside the folder "
                                       "it is unpacked to")
                if member.is_dir():
                    destination.mkdir(parents=True, exist_ok=True)
                    continue
                destination.parent.mkdir(parents=True, exist_ok=True)
                with archive.open(member) as source, open(destination, "wb") as sink:
                    while chunk := source.read(_CHUNK):
                        budget -= len(chunk)
                        if budget < 0:
                            raise ArchiveError(f"{path}: unpacks to more than the limit of "
                                               f"{limit('archive_bytes')} bytes (FLEXLAMBDA_MAX_ARCHIVE_BYTES)")
                        sink.write(chunk)
    except ArchiveError:
        raise
    except (zipfile.BadZipFile, EOFError, ValueError, NotImplementedError, RuntimeError, OSError, zlib.error,
            lzma.LZMAError) as exc:
        # a bad CRC, a truncated member, an unknown compression, or the disk full
        raise ArchiveError(f"{path}: cannot unpack ({getattr(exc, 'strerror', None) or exc})") from None
    return target


def extract_to_temporary(path: str | Path, prefix: str) -> Path:
    """Unpack into a new temporary folder (removed again if unpacking fails)."""
    import tempfile

    folder = Path(tempfile.mkdtemp(prefix=prefix))
    try:
        return extract_archive(path, folder)
    except BaseException:
        shutil.rmtree(folder, ignore_errors=True)
        raise
