"""Lean FMUs: an FMU carries the modules its adapter imports, their packages and their data, nothing else."""
import zipfile
from pathlib import Path

import pytest

from flexlambda.cosim.errors import UserError
from flexlambda.cosim.fmu.builder import build_fmu
from flexlambda.cosim.fmu.bundle import adapter_entries, bundled_files, private_name
from fmu_helpers import SLAVES

TOY = {  # a package with everything the closure must take or leave
    "__init__.py": "",
    "core/__init__.py": "from .units import TABLE\n",
    "core/units.py": "TABLE = {}\n",
    "core/slave.py": "from . import _fast\nfrom .units import TABLE\n\ndef rare():\n    from ..app import helpers\n",
    "core/_fast.abi3.so": "binary",
    "core/_unrelated.cpython-311-x86_64-linux-gnu.so": "binary nobody names",
    "core/kernel/fast.c": "/* a build input */",
    "core/schema/system.xsd": "<xs:schema/>",
    "app/__init__.py": "",
    "app/helpers.py": "import math\nfrom ..core import units as u\n",
    "app/cli.py": "from ..core import slave\n",  # imports the closure, is not in it
    "other/__init__.py": "",
    "other/heavy.py": "import numpy\n",
}


def _toy(tmp_path: Path) -> Path:
    root = tmp_path / "flexlambda"
    for name, text in TOY.items():
        (root / name).parent.mkdir(parents=True, exist_ok=True)
        (root / name).write_text(text)
    return root


def test_the_closure_follows_every_import_of_the_package_and_takes_the_data_it_reads(tmp_path):
    root = _toy(tmp_path)
    files = bundled_files(root, adapter_entries("from flexlambda.core.slave import rare\nimport numpy\n"))
    assert [f.as_posix() for f in files] == [
        "__init__.py", "app/__init__.py", "app/helpers.py",  # rare()'s import, inside a function
        "core/__init__.py", "core/_fast.abi3.so", "core/schema/system.xsd", "core/slave.py", "core/units.py"]


def test_the_private_name_is_derived_from_exactly_the_bundled_files(tmp_path):
    root = _toy(tmp_path / "a")
    one = bundled_files(root, [("core", "units")])
    two = bundled_files(root, [("core", "slave")])
    assert private_name(root, one) == private_name(root, list(reversed(one)))
    assert private_name(root, one) != private_name(root, two)
    # the same files elsewhere: the same name (one import); changed content: another name
    assert private_name(_toy(tmp_path / "b"), one) == private_name(root, one)
    before = private_name(root, one)
    (root / "other" / "heavy.py").write_text("import scipy\n")  # not bundled: no effect
    assert private_name(root, one) == before
    (root / "core" / "units.py").write_text("TABLE = {'m': 1}\n")
    assert private_name(root, one) != before


def test_an_absolute_self_import_inside_the_package_is_refused(tmp_path):
    root = _toy(tmp_path)
    (root / "core" / "units.py").write_text("from flexlambda.core import slave\n")
    with pytest.raises(UserError, match=r"units.py: absolute import of flexlambda \(line 1\)"):
        build_fmu(_adapter(tmp_path, "from flexlambda.core.units import TABLE\n"), tmp_path / "out",
                  package_dir=root)


def _adapter(tmp_path, imports):
    path = tmp_path / "Toy.py"
    path.write_text(imports)
    return path


def test_the_integrator_fmu_carries_only_what_it_imports(tmp_path):
    fmu = build_fmu(SLAVES / "Integrator.py", tmp_path)
    with zipfile.ZipFile(fmu) as archive:
        names = archive.namelist()
    package = {n.split("/")[1] for n in names if n.startswith("resources/_flexlambda_")}
    assert len(package) == 1
    prefix = f"resources/{package.pop()}/"
    bundled = sorted(n[len(prefix):] for n in names if n.startswith(prefix) and "__pycache__" not in n)
    sources = [n for n in bundled if n.endswith(".py")]
    assert sources == ["__init__.py", "cosim/__init__.py", "cosim/fmu/__init__.py", "cosim/fmu/slave.py",
                       "cosim/pythonfmu_compat/__init__.py", "cosim/pythonfmu_compat/wrapper_guard.py"]
    # the optional batched get/set in C, when it was built, and no other compiled library or C source
    assert all(n.startswith("cosim/pythonfmu_compat/_batch_calls.") for n in set(bundled) - set(sources))
    pycs = [n for n in names if n.startswith(prefix) and n.endswith(".pyc")]
    assert len(pycs) == len(sources)
