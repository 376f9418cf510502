"""Archives we are given are refused in one line when unsafe: traversal, links, encryption, corruption, bombs."""
import os
import stat
import subprocess
import sys
import zipfile

import pytest

from flexlambda.cosim.errors import UserError
from flexlambda.cosim.extraction import ArchiveError, check_archive, extract_archive
from flexlambda.cosim.master.component import ComponentError
from flexlambda.cosim.master.fmu_component import LocalFMU
from flexlambda.cosim.ssp import read_system


def _zip(path, members, compression=zipfile.ZIP_DEFLATED):
    with zipfile.ZipFile(path, "w", compression) as archive:
        for name, data in members.items():
            if isinstance(name, zipfile.ZipInfo):
                archive.writestr(name, data)
            else:
                archive.writestr(name, data)
    return path


def _symlink_member(name, target):
    info = zipfile.ZipInfo(name)
    info.external_attr = (stat.S_IFLNK | 0o777) << 16
    return info, target


def _patch_central_directory(path, offset, value: bytes):
    """Overwrite bytes of the first central directory entry (flags at +8, sizes at +20/+24)."""
    data = bytearray(path.read_bytes())
    at = data.index(b"PK\x01\x02")
    data[at + offset:at + offset + len(value)] = value
    path.write_bytes(bytes(data))


def _encrypted(path):
    _zip(path, {"SystemStructure.ssd": "<x/>"})
    _patch_central_directory(path, 8, b"\x01\x00")
    return path


def _bad_crc(path):
    _zip(path, {"SystemStructure.ssd": "<x/>" * 1000})
    data = bytearray(path.read_bytes())
    at = data.index(b"PK\x03\x04") + 30 + len("SystemStructure.ssd") + 5  # inside the compressed data
    data[at] ^= 0xFF
    path.write_bytes(bytes(data))
    return path


def _lying_size(path):
    _zip(path, {"SystemStructure.ssd": b"\0" * 100_000})
    _patch_central_directory(path, 24, (10).to_bytes(4, "little"))  # says 10 bytes, holds 100 kB
    return path


UNSAFE = {
    "parent traversal": (lambda p: _zip(p, {"../evil.txt": "x", "SystemStructure.ssd": "<x/>"}),
                         "outside the folder"),
    "deep traversal": (lambda p: _zip(p, {"resources/../../evil.txt": "x"}), "outside the folder"),
    "absolute path": (lambda p: _zip(p, {"/tmp/flexlambda-evil.txt": "x"}), "outside the folder"),
    "backslash traversal": (lambda p: _zip(p, {"..\\evil.txt": "x"}), "outside the folder"),
    "drive letter": (lambda p: _zip(p, {"C:/evil.txt": "x"}), "outside the folder"),
    "symbolic link": (lambda p: _zip(p, dict([_symlink_member("resources/link", "/etc/passwd")])),
                      "symbolic link"),
    "encrypted member": (_encrypted, "is encrypted"),
    "bad checksum": (_bad_crc, "cannot unpack"),
    "size that lies": (_lying_size, "cannot unpack"),
    "bomb": (lambda p: _zip(p, {"SystemStructure.ssd": b"\0" * 20_000_000}), "FLEXLAMBDA_MAX_ARCHIVE_BYTES"),
    "too many files": (lambda p: _zip(p, {f"f{i}": "" for i in range(50)}), "FLEXLAMBDA_MAX_ARCHIVE_MEMBERS"),
}


@pytest.fixture
def bounds(monkeypatch):
    monkeypatch.setenv("FLEXLAMBDA_MAX_ARCHIVE_BYTES", "10000000")
    monkeypatch.setenv("FLEXLAMBDA_MAX_ARCHIVE_MEMBERS", "40")


@pytest.mark.parametrize("case", UNSAFE, ids=list(UNSAFE))
def test_an_unsafe_archive_is_refused_and_nothing_is_written_outside(tmp_path, bounds, case):
    make, words = UNSAFE[case]
    archive = make(tmp_path / "system.ssp")
    target = tmp_path / "out" / "inside"
    target.mkdir(parents=True)
    with pytest.raises(ArchiveError, match=words) as refusal:
        extract_archive(archive, target)
    assert "\n" not in str(refusal.value) and str(archive) in str(refusal.value)
    assert not (tmp_path / "out" / "evil.txt").exists() and not (tmp_path / "evil.txt").exists()
    with pytest.raises(UserError, match=words):  # and read as an .ssp: the same line, as a UserError
        read_system(archive)


def test_a_safe_archive_unpacks_with_its_folders(tmp_path):
    archive = _zip(tmp_path / "ok.ssp", {"SystemStructure.ssd": "<x/>", "resources/a.ssv": "<y/>"})
    assert len(check_archive(archive)) == 2
    extract_archive(archive, tmp_path)
    assert (tmp_path / "resources" / "a.ssv").read_text() == "<y/>"


def test_an_unsafe_fmu_is_a_component_error(tmp_path, bounds):
    fmu = _zip(tmp_path / "evil.fmu", {"modelDescription.xml": "<fmiModelDescription/>", "../evil.so": "x"})
    with pytest.raises(ComponentError, match="outside the folder"):
        LocalFMU("evil", fmu)
    bomb = _zip(tmp_path / "bomb.fmu", {"modelDescription.xml": b" " * 20_000_000})
    with pytest.raises(ComponentError, match="FLEXLAMBDA_MAX_ARCHIVE_BYTES"):
        LocalFMU("bomb", bomb)


@pytest.mark.parametrize("command", ["run", "validate"])
def test_the_command_line_refuses_a_bomb_in_one_line_and_leaves_no_temporary_folder(tmp_path, command):
    bomb = _zip(tmp_path / "bomb.ssp", {"SystemStructure.ssd": b"\0" * 20_000_000})
    temporary = tmp_path / "tmp"
    temporary.mkdir()
    env = {"FLEXLAMBDA_MAX_ARCHIVE_BYTES": "10000000", "TMPDIR": str(temporary)}
    args = ["run", "--ssp", str(bomb), "--out", str(tmp_path / "o")] if command == "run" else ["validate", str(bomb)]
    done = subprocess.run([sys.executable, "-m", "flexlambda.cli", *args], capture_output=True, text=True,
                          timeout=120, env={**os.environ, **env})
    assert done.returncode != 0
    assert "FLEXLAMBDA_MAX_ARCHIVE_BYTES" in done.stderr + done.stdout and "Traceback" not in done.stderr
    if command == "run":
        assert len(done.stderr.strip().splitlines()) == 1
    assert list(temporary.iterdir()) == []
