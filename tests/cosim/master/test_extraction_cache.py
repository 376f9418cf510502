"""Extracted FMUs are reused by the later instances of a process, one instance at a time, as extracted."""
import os
import shutil
import subprocess
import sys

import pytest

from flexlambda.cosim.master import fmu_component
from flexlambda.cosim.master.fmu_component import EXTRACTIONS, LocalFMU


@pytest.fixture
def extractions(monkeypatch):
    """Counts the extractions (our checked unpacking); the cache starts empty and is emptied again afterwards."""
    EXTRACTIONS.clear()
    calls = []
    real = fmu_component.extract_to_temporary

    def counting(*args, **kwargs):
        calls.append(args[0])
        return real(*args, **kwargs)
    monkeypatch.setattr(fmu_component, "extract_to_temporary", counting)
    yield calls
    EXTRACTIONS.clear()


def run(fmu: LocalFMU, steps: int = 5) -> list[float]:
    fmu.instantiate()
    fmu.setup_experiment(0.0)
    fmu.set_real([fmu.variables["u"].value_reference], [1.5])
    fmu.enter_initialization_mode()
    fmu.exit_initialization_mode()
    for k in range(steps):
        fmu.do_step(0.1 * k, 0.1)
    return fmu.get_real([fmu.variables["y"].value_reference])


def test_the_next_instance_of_the_same_archive_unzips_nothing(integrator_fmu, tmp_path, extractions):
    first = LocalFMU("a", integrator_fmu)
    expected = run(first)
    first.terminate()
    first.free()
    assert len(extractions) == 1 and len(EXTRACTIONS.cached()) == 1
    # another path, the same bytes (a .ssp is unpacked anew for every run): the same folder
    copy = shutil.copy(integrator_fmu, tmp_path / "again.fmu")
    for _ in range(3):
        again = LocalFMU("a", copy)
        assert run(again) == expected
        again.terminate()
        again.free()
    assert len(extractions) == 1 and len(EXTRACTIONS.cached()) == 1


def test_instances_alive_at_once_get_a_folder_each(integrator_fmu, extractions):
    one, two = LocalFMU("one", integrator_fmu), LocalFMU("two", integrator_fmu)
    assert run(one) == run(two)
    one.free()
    two.free()
    assert len(extractions) == 2 and len(EXTRACTIONS.cached()) == 2
    three = LocalFMU("three", integrator_fmu)
    run(three)
    three.free()
    assert len(extractions) == 2


def test_a_folder_the_fmu_changed_is_removed_not_reused(integrator_fmu, extractions):
    fmu = LocalFMU("a", integrator_fmu)
    run(fmu)
    folder = fmu._unzip_dir
    with open(os.path.join(folder, "resources", "written.txt"), "w") as f:  # as an FMU writing a cache might
        f.write("state")
    fmu.free()
    assert not os.path.exists(folder) and EXTRACTIONS.cached() == []
    run(again := LocalFMU("a", integrator_fmu))
    again.free()
    assert len(extractions) == 2


EXIT = """
import sys
from flexlambda.cosim.master.fmu_component import EXTRACTIONS, LocalFMU
fmu = LocalFMU("a", sys.argv[1])
fmu.instantiate()
fmu.setup_experiment(0.0)
fmu.enter_initialization_mode()
fmu.exit_initialization_mode()
fmu.do_step(0.0, 0.1)
fmu.terminate()
fmu.free()
print(EXTRACTIONS.cached()[0])
"""


def test_the_cached_folders_are_removed_at_exit(integrator_fmu):
    done = subprocess.run([sys.executable, "-c", EXIT, str(integrator_fmu)], capture_output=True, text=True,
                          timeout=60)
    assert done.returncode == 0, done.stderr
    folder = done.stdout.strip().splitlines()[-1]
    assert folder and not os.path.exists(folder)

