"""Extractions kept for later processes (extraction.ExtractionStore, EXTRACTIONS.kept_in): reused as they
were unpacked, a new copy for a changed archive, a changed copy set aside and unpacked anew, one whole
copy when processes unpack at once."""
import os
import threading
import zipfile
from pathlib import Path

import pytest
from component_calls import initialize, vr

from flexlambda.cosim import extraction
from flexlambda.cosim.extraction import ArchiveError, ExtractionStore
from flexlambda.cosim.master.fmu_component import EXTRACTIONS, LocalFMU

FILES = {"modelDescription.xml": b"<fmiModelDescription/>", "resources/data.txt": b"table",
         "resources/pkg/module.py": b"X = 1\n", "resources/pkg/__pycache__/module.cpython-311.pyc": b"code"}


def archive(path: Path, files: dict[str, bytes] = FILES) -> Path:
    with zipfile.ZipFile(path, "w") as zout:
        for name, data in files.items():
            zout.writestr(name, data)
    return path


def contents(folder: str) -> dict[str, bytes]:
    root = Path(folder)
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


@pytest.fixture
def unpacked(monkeypatch):
    """The archives unpacked (our checked unpacking), in order."""
    calls = []
    real = extraction.extract_archive

    def counting(path, target):
        calls.append(Path(path).name)
        return real(path, target)
    monkeypatch.setattr(extraction, "extract_archive", counting)
    return calls


def acquire(store_dir: Path, fmu: Path) -> str:
    """What a new process gets: a store of its own over the same folder."""
    return ExtractionStore(store_dir).acquire(fmu, EXTRACTIONS.digest(str(fmu)))


def test_the_next_process_uses_the_kept_copy_without_unpacking(tmp_path, unpacked):
    fmu = archive(tmp_path / "a.fmu")
    first = acquire(tmp_path / "store", fmu)
    assert contents(first) == FILES and unpacked == ["a.fmu"]
    # byte code Python adds beside a source is no change
    (Path(first) / "resources" / "__pycache__").mkdir()
    (Path(first) / "resources" / "__pycache__" / "adapter.cpython-311.pyc").write_bytes(b"code")
    assert acquire(tmp_path / "store", fmu) == first
    assert unpacked == ["a.fmu"]
    assert (tmp_path / "store").stat().st_mode & 0o777 == 0o700  # the user's own


def test_a_changed_archive_gets_a_copy_of_its_own(tmp_path, unpacked):
    fmu = archive(tmp_path / "a.fmu")
    old = acquire(tmp_path / "store", fmu)
    archive(fmu, {**FILES, "resources/data.txt": b"another table"})
    new = acquire(tmp_path / "store", fmu)
    assert new != old and contents(new)["resources/data.txt"] == b"another table"
    assert contents(old) == FILES  # the other archive's copy is untouched
    assert unpacked == ["a.fmu", "a.fmu"]


@pytest.mark.parametrize("change", ["edited", "cut short", "removed", "added", "byte code rewritten"])
def test_a_copy_changed_since_it_was_unpacked_is_replaced_by_a_fresh_one(tmp_path, unpacked, change):
    fmu = archive(tmp_path / "a.fmu")
    folder = Path(acquire(tmp_path / "store", fmu))
    target = folder / "resources" / "data.txt"
    if change == "edited":  # the same size and modification time as before: only the bytes differ...
        status = target.stat()
        target.write_bytes(b"TABLE")
        os.utime(target, ns=(status.st_atime_ns, status.st_mtime_ns + 1))  # ...and the time, by 1 ns
    elif change == "cut short":
        target.write_bytes(b"")
    elif change == "removed":
        target.unlink()
    elif change == "added":
        (folder / "resources" / "injected.py").write_bytes(b"import os\n")
    else:  # the archive's own byte code is what runs: it is checked like any file
        (folder / "resources" / "pkg" / "__pycache__" / "module.cpython-311.pyc").write_bytes(b"other code")
    again = acquire(tmp_path / "store", fmu)
    assert contents(again) == FILES
    assert unpacked == ["a.fmu", "a.fmu"]
    assert [p.name for p in (tmp_path / "store").iterdir()] == [Path(again).parent.name]  # nothing left over


def test_processes_unpacking_at_once_keep_one_whole_copy(tmp_path, unpacked):
    fmu = archive(tmp_path / "a.fmu", {**FILES, **{f"resources/f{i}.bin": os.urandom(20_000) for i in range(40)}})
    with zipfile.ZipFile(fmu) as zin:
        expected = {name: zin.read(name) for name in zin.namelist()}
    start = threading.Barrier(4)
    folders, errors = [], []

    def one_process():
        start.wait()
        try:
            folders.append(acquire(tmp_path / "store", fmu))
        except Exception as exc:  # collected: the assertion below names it
            errors.append(exc)
    threads = [threading.Thread(target=one_process) for _ in range(4)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert not errors and len(set(folders)) == 1
    assert contents(folders[0]) == expected
    assert [p.name for p in (tmp_path / "store").iterdir()] == [Path(folders[0]).parent.name]


def test_a_refused_archive_leaves_nothing_behind(tmp_path):
    bad = archive(tmp_path / "bad.fmu", {"../outside.txt": b"x"})
    with pytest.raises(ArchiveError, match="outside the folder"):
        acquire(tmp_path / "store", bad)
    assert list((tmp_path / "store").iterdir()) == []
    assert not (tmp_path / "outside.txt").exists()


def test_only_the_most_recently_used_copies_stay(tmp_path):
    store = ExtractionStore(tmp_path / "store", keep=2)
    left = tmp_path / "store" / ".0123456789abcdef-killed"  # an unpacking its process did not finish
    (left / "files").mkdir(parents=True)
    os.utime(left, (0, 0))
    folders = {}
    for name in ("a", "b", "c"):
        fmu = archive(tmp_path / f"{name}.fmu", {**FILES, "resources/data.txt": name.encode()})
        folders[name] = store.acquire(fmu, EXTRACTIONS.digest(str(fmu)))
    assert not os.path.exists(folders["a"]) and os.path.isdir(folders["b"]) and os.path.isdir(folders["c"])
    assert not left.exists()


def run(fmu: LocalFMU) -> list[float]:
    """A few steps of the Integrator from u = 1.5, then the FMU freed (its folder given back)."""
    initialize(fmu, {"u": 1.5})
    for k in range(5):
        fmu.do_step(0.1 * k, 0.1)
    values = fmu.get_real(vr(fmu, "y"))
    fmu.terminate()
    fmu.free()
    return values


def test_an_fmu_runs_from_its_kept_copy_and_the_next_instance_reuses_it(integrator_fmu, tmp_path, unpacked):
    EXTRACTIONS.clear()
    expected = run(LocalFMU("a", integrator_fmu))  # from a folder of this process only
    EXTRACTIONS.clear()
    with EXTRACTIONS.kept_in(tmp_path / "store"):
        first = LocalFMU("a", integrator_fmu)
        assert run(first) == expected
        assert run(LocalFMU("a", integrator_fmu)) == expected
    kept = [p for p in (tmp_path / "store").iterdir() if p.is_dir()]  # the copies (besides: archives.json)
    assert len(kept) == 1 and unpacked.count(integrator_fmu.name) == 2  # this process's folder, the kept one
    assert EXTRACTIONS.cached() == []
    EXTRACTIONS.clear()  # what the exit does: the kept copy stays for the next process
    assert kept[0].is_dir()
    assert run(LocalFMU("a", integrator_fmu)) == expected  # outside kept_in: this process's own folder again
    EXTRACTIONS.clear()


def test_an_fmu_of_the_store_is_described_from_its_kept_copy_and_gives_it_back_unused(
        integrator_fmu, tmp_path, unpacked, monkeypatch):
    EXTRACTIONS.clear()
    outside = LocalFMU("a", integrator_fmu)  # described from the archive
    with EXTRACTIONS.kept_in(tmp_path / "store"):
        LocalFMU("a", integrator_fmu).free()  # unpacks the kept copy, never instantiated
        opened = []
        real_zip = zipfile.ZipFile
        monkeypatch.setattr(zipfile, "ZipFile", lambda file, *a, **k: opened.append(file) or real_zip(file, *a, **k))
        inside = LocalFMU("a", integrator_fmu)
        assert opened == []  # neither the archive's directory checked again nor its modelDescription.xml unzipped
        assert (inside.variables, inside.capabilities) == (outside.variables, outside.capabilities)
        monkeypatch.setattr(zipfile, "ZipFile", real_zip)
        assert run(inside) == run(outside)
        assert unpacked == [integrator_fmu.name]  # the kept copy only: the unused instance gave it back
    EXTRACTIONS.clear()


def test_a_store_that_cannot_be_written_is_no_error(integrator_fmu, tmp_path, unpacked):
    blocked = tmp_path / "not-a-folder"
    blocked.write_text("a file where the store would be")
    assert ExtractionStore(blocked).acquire(integrator_fmu, EXTRACTIONS.digest(str(integrator_fmu))) is None
    EXTRACTIONS.clear()
    with EXTRACTIONS.kept_in(blocked):
        assert run(LocalFMU("a", integrator_fmu)) == run(LocalFMU("a", integrator_fmu))
    assert len(EXTRACTIONS.cached()) == 1  # this process's own folder, as without a store
    EXTRACTIONS.clear()


def test_a_kept_ssp_is_read_from_its_copy_and_its_fmus_hashes_are_known_while_they_are_as_unpacked(
        tmp_path, c_fmu, unpacked, monkeypatch):
    from cosim_ssd import two_masses

    from flexlambda.cosim.fmu.ssp_pack import pack_ssp
    from flexlambda.cosim.ssp import read_system

    ssd = two_masses(tmp_path / "sys", c_fmu)
    ssp = pack_ssp(ssd, {"mass1": c_fmu("Mass"), "mass2": c_fmu("Mass"), "spring": c_fmu("SpringDamper")}, [],
                   tmp_path / "two.ssp")
    hashed = []
    real_digest = extraction.file_digest
    monkeypatch.setattr("flexlambda.cosim.master.fmu_component.file_digest",
                        lambda path: hashed.append(Path(path).name) or real_digest(path))
    with EXTRACTIONS.kept_in(tmp_path / "store"):
        first = read_system(ssp, kept_copy=EXTRACTIONS.kept_copy)
        assert unpacked == ["two.ssp"] and first._tempdir is None  # a kept copy: nothing to remove after
        second = read_system(ssp, kept_copy=EXTRACTIONS.kept_copy)  # the next process's read
        assert unpacked == ["two.ssp"] and second.base_dir == first.base_dir
        mass = second.components["mass1"].source
        hashed.clear()
        assert EXTRACTIONS.digest(mass) == real_digest(mass) and hashed == []  # recorded as unpacked
        os.utime(mass, ns=(1, 1))  # the FMU file no longer as unpacked: hashed again, its copy unpacked anew
        assert EXTRACTIONS.digest(mass) == real_digest(mass) and hashed == [Path(mass).name]
        read_system(ssp, kept_copy=EXTRACTIONS.kept_copy)
        assert unpacked == ["two.ssp", "two.ssp"]


@pytest.fixture
def hashed(monkeypatch):
    """The archives whose bytes were hashed, in order."""
    calls = []
    real = extraction.file_digest
    monkeypatch.setattr("flexlambda.cosim.master.fmu_component.file_digest",
                        lambda path: calls.append(Path(path).name) or real(path))
    return calls


def settled(monkeypatch, seconds: float = 0.05) -> None:
    """Files count as settled after ``seconds`` (instead of the store's SETTLED), and this long has passed."""
    import time

    monkeypatch.setattr(ExtractionStore, "SETTLED", seconds)
    time.sleep(1.2 * seconds)


def test_an_archive_as_it_was_hashed_is_not_read_again_by_a_later_process(tmp_path, hashed, monkeypatch):
    path = archive(tmp_path / "a.zip")
    settled(monkeypatch)
    with EXTRACTIONS.kept_in(tmp_path / "store"):
        first = EXTRACTIONS.digest(str(path))
        assert EXTRACTIONS.digest(str(path)) == first == extraction.file_digest(path)
    assert hashed == ["a.zip"]
    with EXTRACTIONS.kept_in(tmp_path / "other"):  # a store that has not seen it hashes it
        EXTRACTIONS.digest(str(path))
    assert hashed == ["a.zip", "a.zip"]


def test_an_archive_rewritten_in_place_with_the_same_size_is_hashed_anew(tmp_path, hashed, monkeypatch):
    path = archive(tmp_path / "a.zip")
    settled(monkeypatch)
    with EXTRACTIONS.kept_in(tmp_path / "store"):
        before = EXTRACTIONS.digest(str(path))
        data = bytearray(path.read_bytes())
        data[-1] ^= 1
        with open(path, "r+b") as f:  # the same inode, the same size
            f.write(data)
        assert EXTRACTIONS.digest(str(path)) == extraction.file_digest(path) != before
    assert hashed == ["a.zip", "a.zip"]


def test_an_archive_just_written_is_not_recorded(tmp_path, hashed):
    path = archive(tmp_path / "a.zip")
    with EXTRACTIONS.kept_in(tmp_path / "store"):
        EXTRACTIONS.digest(str(path))
        EXTRACTIONS.digest(str(path))
    assert hashed == ["a.zip", "a.zip"]  # within SETTLED of its change, a rewrite could keep its times


@pytest.mark.parametrize("spoil", ["", "{not json", "[]", '{"KEY": [[1, 2], "x"]}', '{"KEY": "x"}'],
                         ids=["empty", "not-json", "not-an-object", "wrong-identity", "not-a-record"])
def test_a_spoiled_record_of_hashes_is_no_error_and_is_replaced(tmp_path, hashed, monkeypatch, spoil):
    path = archive(tmp_path / "a.zip")
    settled(monkeypatch)
    store = tmp_path / "store"
    store.mkdir()
    (store / ExtractionStore.ARCHIVES).write_text(spoil.replace("KEY", str(path)))
    with EXTRACTIONS.kept_in(store):
        assert EXTRACTIONS.digest(str(path)) == extraction.file_digest(path)
        assert EXTRACTIONS.digest(str(path)) == extraction.file_digest(path)
    assert hashed == ["a.zip"]
