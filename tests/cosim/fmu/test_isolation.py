"""Two FMUs bundling different versions of the package live side by side in one process."""
import shutil

import pytest

from flexlambda.cosim.fmu.builder import build_fmu
from flexlambda.cosim.fmu.bundle import package_root, private_name, rewrite_imports
from fmu_helpers import SLAVES, run_isolated

TWO_IN_ONE = """
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

values = []
for path in sys.argv[1:]:
    md = read_model_description(path)
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(path), modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName=path)
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    fmu.doStep(0.0, 0.1)
    values.append(fmu.getReal([0])[0])
    # kept alive on purpose: both are loaded at the same time
print(" ".join(repr(v) for v in values))
print(" ".join(sorted(m for m in sys.modules if m.startswith("_flexlambda_") and m.count(".") == 0)))
"""


def _package_version(tmp_path, version):
    copy = tmp_path / f"v{version}" / "flexlambda"
    shutil.copytree(package_root(), copy, ignore=shutil.ignore_patterns("__pycache__"))
    (copy / "toyversion.py").write_text(f"VERSION = {version}\n")
    return copy


@pytest.mark.slow
def test_two_bundled_versions_keep_their_own_behaviour(tmp_path):
    fmus = [build_fmu(SLAVES / "Versioned.py", tmp_path / f"out{v}", package_dir=_package_version(tmp_path, v))
            for v in (1, 2)]
    result = run_isolated(TWO_IN_ONE, *map(str, fmus))
    assert result.returncode == 0, result.stderr
    values, packages = result.stdout.splitlines()
    assert values == "1.0 2.0"
    assert len(packages.split()) == 2


def test_private_name_follows_the_content(tmp_path):
    one, two = _package_version(tmp_path, 1), _package_version(tmp_path, 2)
    assert private_name(one) != private_name(two)
    assert private_name(one) == private_name(one)
    assert private_name(one).startswith("_flexlambda_")


def test_rewrite_imports_touches_only_flexlambda():
    source = ("import os\nfrom flexlambda.robot.model import robot\nimport flexlambda.robot.model.robot as r\n"
              "from flexlambda_other import x\nfrom . import y\nfrom flexlambda import (\n    errors,\n)\n"
              "text = 'from flexlambda import nothing'\n")
    rewritten = rewrite_imports(source, "_flexlambda_abc")
    assert rewritten == ("import os\nfrom _flexlambda_abc.robot.model import robot\nimport _flexlambda_abc.robot.model.robot as r\n"
                         "from flexlambda_other import x\nfrom . import y\nfrom _flexlambda_abc import (\n"
                         "    errors,\n)\ntext = 'from flexlambda import nothing'\n")
