"""An FMU's interface kept beside its kept copy (master/fmu_interface.py): read from there by the next
process, parsed anew for a changed FMU or copy, and for a kept file cut short, edited or not ours."""
import json
from pathlib import Path

import attrs
import pytest

from flexlambda.cosim.master import fmu_component, fmu_interface
from flexlambda.cosim.master.fmu_component import EXTRACTIONS, LocalFMU
from flexlambda.cosim.master.fmu_interface import KEPT_NAME, read_interface
from fmu_helpers import edited_model_description


@pytest.fixture
def parsed(monkeypatch):
    """The FMUs whose modelDescription.xml was parsed, in order."""
    calls = []
    real = fmu_interface.read_interface

    def counting(filename, label=None):
        calls.append(Path(label or filename).name)
        return real(filename, label)
    monkeypatch.setattr(fmu_interface, "read_interface", counting)
    monkeypatch.setattr(fmu_component, "read_interface", counting)
    EXTRACTIONS.clear()
    yield calls
    EXTRACTIONS.clear()


def interface_of(fmu_path: Path) -> tuple:
    """A LocalFMU's interface as comparable values (fmpy's units compare by identity), the FMU given back."""
    fmu = LocalFMU("a", fmu_path)
    try:
        return (fmu.header, fmu.variables, fmu.capabilities,
                {name: attrs.asdict(unit) for name, unit in fmu.unit_definitions.items()})
    finally:
        fmu.free()


def expected(fmu_path: Path) -> tuple:
    header, variables, capabilities, units = read_interface(fmu_path)
    return header, variables, capabilities, {name: attrs.asdict(unit) for name, unit in units.items()}


def kept_file(store: Path) -> Path:
    (path,) = store.glob(f"*/{KEPT_NAME}")
    return path


def changed_fmu(source: Path, target: Path) -> Path:
    """``source`` with another start value of its input ``u``: another FMU, whose interface differs."""
    return edited_model_description(source, target, b'<Real start="0" unit="N"/>', b'<Real start="7" unit="N"/>')


def test_the_next_process_reads_the_kept_interface_instead_of_the_xml(integrator_fmu, tmp_path, parsed):
    store = tmp_path / "store"
    with EXTRACTIONS.kept_in(store):
        first = interface_of(integrator_fmu)
        assert parsed == [integrator_fmu.name] and kept_file(store).is_file()
        assert interface_of(integrator_fmu) == first == expected(integrator_fmu)
    assert parsed == [integrator_fmu.name]  # the second instance read the kept file


def test_a_changed_fmu_is_parsed_anew(integrator_fmu, tmp_path, parsed):
    changed = changed_fmu(integrator_fmu, tmp_path / "Integrator.fmu")
    with EXTRACTIONS.kept_in(tmp_path / "store"):
        interface_of(integrator_fmu)
        mine = interface_of(changed)
    assert parsed == [integrator_fmu.name, changed.name]
    assert mine == expected(changed) and mine[1]["u"].start == "7"


def test_a_kept_copy_whose_description_was_changed_is_unpacked_and_parsed_anew(integrator_fmu, tmp_path, parsed):
    store = tmp_path / "store"
    with EXTRACTIONS.kept_in(store):
        interface_of(integrator_fmu)
        description = kept_file(store).parent / "files" / "modelDescription.xml"
        description.write_bytes(description.read_bytes().replace(b'start="0"', b'start="7"', 1))
        assert interface_of(integrator_fmu) == expected(integrator_fmu)  # the archive's, not the edit's
    assert parsed == [integrator_fmu.name, integrator_fmu.name]


def _edited(text: str) -> str:
    data = json.loads(text)
    data["interface"]["variables"][0][1] = 99  # another value reference, the content's hash left as it was
    return json.dumps(data)


def _other_format(text: str) -> str:
    data = json.loads(text)
    data["format"] = 99
    return json.dumps(data)


def _malformed_with_its_hash(text: str) -> str:
    data = json.loads(text)
    data["interface"]["variables"] = [[]]  # no interface at all, hashed as if it were one
    data["sha256"] = fmu_interface._digest(data["interface"])
    return json.dumps(data)


@pytest.mark.parametrize("spoil", [lambda text: text[: len(text) // 2], lambda text: "", lambda text: "\0\xff",
                                   lambda text: "[]", _edited, _other_format, _malformed_with_its_hash],
                         ids=["cut-short", "empty", "not-json", "not-an-object", "edited", "another-format",
                              "malformed-with-its-hash"])
def test_a_kept_file_not_whole_or_not_ours_is_parsed_anew_silently_and_replaced(integrator_fmu, tmp_path, parsed,
                                                                                spoil, capfd):
    store = tmp_path / "store"
    with EXTRACTIONS.kept_in(store):
        interface_of(integrator_fmu)
        kept = kept_file(store)
        whole = kept.read_text()
        kept.write_text(spoil(whole))
        assert interface_of(integrator_fmu) == expected(integrator_fmu)
        assert kept.read_text() == whole  # replaced by the whole one
        assert interface_of(integrator_fmu) == expected(integrator_fmu)
    assert parsed == [integrator_fmu.name] * 2
    assert capfd.readouterr().err == ""


def test_outside_a_store_nothing_is_kept(integrator_fmu, tmp_path, parsed):
    interface_of(integrator_fmu)
    interface_of(integrator_fmu)
    assert parsed == [integrator_fmu.name] * 2
