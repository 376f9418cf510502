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

import hashlib
import json
import lzma
import os
import shutil
import stat
import tempfile
import threading
import time
import zipfile
import zlib
from pathlib import Path

from .limits import limit

_CHUNK = 1 << 20


class ArchiveError(ValueError):
    """An archive we refuse to unpack; the message is one line naming it and why."""


def _unsafe_name(name: str) -> bool:
    return (name.startswith(("/", "\\")) or (len(name) > 1 and name[1] == ":")
            or ".." in name.replace("\\", "/").split("/") or "\0" in name)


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
    folder = Path(tempfile.mkdtemp(prefix=prefix))
    try:
        return extract_archive(path, folder)
    except BaseException:
        shutil.rmtree(folder, ignore_errors=True)
        raise


def file_digest(path: str | Path) -> str:
    """The SHA-256 of a file's bytes, in hex."""
    sha = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(_CHUNK), b""):
            sha.update(block)
    return sha.hexdigest()


def _identity(path: str | Path) -> tuple[str, list[int]]:
    """(absolute path, [device, inode, size, modification time, change time in ns]) of a file."""
    status = os.stat(path)
    return (os.path.abspath(path),
            [status.st_dev, status.st_ino, status.st_size, status.st_mtime_ns, status.st_ctime_ns])


# -- what an unpacked folder holds --------------------------------------------------

Snapshot = dict  # file relative to the folder -> (size, modification time in ns)
_WRITTEN_BY_PYTHON = "__pycache__"  # where the interpreter may add byte code beside the sources


def snapshot(folder: str | Path) -> Snapshot:
    """Every file below ``folder`` with its size and modification time."""
    found: Snapshot = {}

    def visit(path: str, prefix: str) -> None:
        with os.scandir(path) as scan:
            entries = sorted(scan, key=lambda entry: entry.name)
        for entry in entries:
            if entry.is_dir(follow_symlinks=False):
                visit(entry.path, f"{prefix}{entry.name}/")
            else:
                status = entry.stat(follow_symlinks=False)
                found[prefix + entry.name] = [status.st_size, status.st_mtime_ns]
    visit(os.fspath(folder), "")
    return found


def unchanged(folder: str | Path, before: Snapshot) -> bool:
    """Whether ``folder`` holds the files of ``before`` as they were, and besides them only byte code
    that Python added in a ``__pycache__`` (a file written, removed or rewritten since: False; so is
    byte code of the archive's own that was rewritten, which is then unpacked anew)."""
    if not os.path.isdir(folder):
        return False
    now = snapshot(folder)
    return (all(now.get(name) == state for name, state in before.items())
            and all(_WRITTEN_BY_PYTHON in name.split("/")[:-1] for name in now.keys() - before.keys()))


class ExtractionStore:
    """Unpacked archives kept in a folder for later processes, by the hash of the archive's bytes.

    ``<folder>/<digest>/files`` is the unpacked archive, ``<digest>/snapshot.json``
    its files as unpacked, and beside them what callers derived from them (``beside``). Safe with concurrent processes: an archive is unpacked
    into a folder of its own and renamed into place whole, so a reader sees a
    complete copy or none; two processes that unpack the same archive at once
    keep the first copy. Safe against changes: a copy is used only while it holds
    the files it was unpacked with as they were (sizes and modification times,
    the archive's byte code included: it is what runs), and nothing else but byte
    code Python added, so a copy that was edited, cut short, removed from or
    added to is set aside and unpacked anew. The folder is the user's own
    (mode 0700); the ``keep`` most recently used copies stay, older ones and
    unpackings left half done for an hour are removed. A folder that cannot be
    written is no error: ``acquire`` says so, and the caller unpacks elsewhere.
    """

    FILES, SNAPSHOT, DIGESTS = "files", "snapshot.json", "digests.json"

    @classmethod
    def beside(cls, folder: str | Path, name: str) -> Path:
        """Where a caller may keep a file ``name`` of its own beside the copy ``folder`` (what it derived
        from the copy's files): it goes when the copy goes."""
        return Path(folder).parent / name

    # archive -> the hash of its bytes, with the file's identity then (device, inode, size, modification
    # and change time; the change time no program sets): a later process that finds the file as it was
    # need not read it again. Only a file unchanged for SETTLED seconds is recorded, so that a rewrite
    # within the clock's resolution (the same times, the same size) cannot go unseen.
    ARCHIVES, ARCHIVES_KEPT, SETTLED = "archives.json", 64, 1.0

    def __init__(self, folder: str | Path, keep: int = 16):
        self.folder, self.keep = Path(folder), keep

    def known_digest(self, archive: str | Path) -> str | None:
        """The hash recorded for ``archive`` while its file is the one hashed then, else None."""
        try:
            key, identity = _identity(archive)
            recorded = json.loads((self.folder / self.ARCHIVES).read_text())[key]
        except (OSError, ValueError, KeyError, TypeError):
            return None
        if isinstance(recorded, list) and len(recorded) == 2 and recorded[0] == identity and \
                isinstance(recorded[1], str) and len(recorded[1]) == 64:
            return recorded[1]
        return None

    def record_digest(self, archive: str | Path, digest: str) -> None:
        """Record the hash of ``archive``'s bytes for ``known_digest`` (a store that cannot be written: not)."""
        try:
            key, identity = _identity(archive)
            if time.time_ns() - max(identity[3], identity[4]) < self.SETTLED * 1e9:
                return
            try:
                records = json.loads((self.folder / self.ARCHIVES).read_text())
                records = records if isinstance(records, dict) else {}
            except (OSError, ValueError):
                records = {}
            records.pop(key, None)
            records[key] = [identity, digest]  # the most recent last; the oldest go first
            text = json.dumps(dict(list(records.items())[-self.ARCHIVES_KEPT:]))
            self.folder.mkdir(mode=0o700, parents=True, exist_ok=True)
            temporary = self.folder / f".{self.ARCHIVES}.{os.getpid()}-{threading.get_ident()}"
            temporary.write_text(text)
            os.replace(temporary, self.folder / self.ARCHIVES)  # a reader sees the whole file or the last one
        except OSError:
            pass

    def acquire(self, archive: str | Path, digest: str, *, with_digests: bool = False) -> str | None:
        """The folder of a checked copy of ``archive`` (whose hash is ``digest``), unpacked first if
        needed; None when the store cannot be written; ArchiveError for an archive refused.
        ``with_digests``: a copy unpacked now also records the hash of each of its files
        (``digests``), so that archives inside it need not be read again to be known."""
        entry = self.folder / digest
        if self._intact(entry):
            try:
                os.utime(entry)  # recently used: kept by the pruning
            except OSError:
                pass
            return str(entry / self.FILES)
        try:
            self.folder.mkdir(mode=0o700, parents=True, exist_ok=True)
            staging = Path(tempfile.mkdtemp(prefix=f".{digest[:16]}-", dir=self.folder))
        except OSError:
            return None
        try:
            (staging / self.FILES).mkdir()
            extract_archive(archive, staging / self.FILES)
            (staging / self.SNAPSHOT).write_text(json.dumps(snapshot(staging / self.FILES)))
            if with_digests:
                (staging / self.DIGESTS).write_text(json.dumps(
                    {name: file_digest(staging / self.FILES / name) for name in snapshot(staging / self.FILES)}))
            if entry.exists() and not self._intact(entry):
                self.discard(entry)  # changed since it was unpacked: this copy takes its place
            try:
                os.rename(staging, entry)  # atomic; refused when another process put a copy there first
            except OSError:
                if not self._intact(entry):
                    return None
        except OSError:  # the snapshot not written: the store is not writable
            return None
        finally:
            shutil.rmtree(staging, ignore_errors=True)
        self._prune(entry)
        return str(entry / self.FILES)

    @classmethod
    def digests(cls, folder: str | Path) -> dict[str, tuple[list[int], str]]:
        """A copy's file -> (its size and modification time as unpacked, the hash of its bytes then), for the
        files ``acquire`` recorded hashes of; the caller trusts a hash only while the file is as unpacked."""
        entry = Path(folder).parent
        try:
            before, hashes = (json.loads((entry / name).read_text()) for name in (cls.SNAPSHOT, cls.DIGESTS))
        except (OSError, ValueError):
            return {}
        return {name: (before[name], hashes[name]) for name in hashes if name in before}

    def _intact(self, entry: Path) -> bool:
        try:
            before = json.loads((entry / self.SNAPSHOT).read_text())
        except (OSError, ValueError):
            return False
        return isinstance(before, dict) and unchanged(entry / self.FILES, before)

    def discard(self, entry: Path) -> None:
        """Remove a copy: renamed aside first, so no reader takes it for a whole one meanwhile."""
        aside = entry.with_name(f".{entry.name[:16]}-old-{os.getpid()}-{threading.get_ident()}")
        try:
            os.rename(entry, aside)
        except OSError:
            return  # gone already, or set aside by another process
        shutil.rmtree(aside, ignore_errors=True)

    def _prune(self, keep: Path) -> None:
        try:
            entries = [(p.stat().st_mtime, p) for p in self.folder.iterdir() if p != keep and p.name != self.ARCHIVES]
        except OSError:
            return
        copies = sorted((entry for entry in entries if not entry[1].name.startswith(".")), reverse=True)
        for _, old in copies[self.keep - 1:]:
            self.discard(old)
        for mtime, left in entries:  # an unpacking or a removal that a killed process left half done
            if left.name.startswith(".") and mtime < time.time() - 3600:
                shutil.rmtree(left, ignore_errors=True)
