"""pythonfmu 0.7.0's reference bugs (see flexlambda/fmu/wrapper_guard.py) and our work-around.

Reproducer: many short runs, each in a fresh process that instantiates, steps
and frees a toy FMU several times and exits; every exit status must be 0.
FLEXLAMBDA_ABORT_RUNS raises the number of runs (200 for the full check).
"""
import os
import sys
from concurrent.futures import ThreadPoolExecutor

import pytest
from pythonfmu.builder import FmuBuilder

from flexlambda.fmu.builder import build_fmu
from fmu_helpers import SLAVES, run_isolated

RUNS = int(os.environ.get("FLEXLAMBDA_ABORT_RUNS", "16"))

INSTANTIATE_STEP_FREE = """
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

path, repeats = sys.argv[1], int(sys.argv[2])
md = read_model_description(path)
unzipped = extract(path)
statuses = []
for i in range(repeats):
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName=f"run{i}")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    t, status = 0.0, "ok"
    while t < 0.5:
        try:
            fmu.doStep(t, 0.1)
        except Exception as exc:
            status = str(exc)
            break
        t += 0.1
    statuses.append(status)
    fmu.terminate()
    fmu.freeInstance()
print(statuses[0])
"""


def _runs(fmu, runs, repeats=5):
    with ThreadPoolExecutor(max_workers=2) as pool:
        return list(pool.map(lambda _: run_isolated(INSTANTIATE_STEP_FREE, str(fmu), str(repeats)), range(runs)))


@pytest.fixture(scope="module")
def thin_fmus(tmp_path_factory):
    out = tmp_path_factory.mktemp("thin")
    sys.path.insert(0, str(SLAVES))
    try:
        plain = FmuBuilder.build_FMU(SLAVES / "Thin.py", dest=out / "plain", project_files=[SLAVES / "thin_base.py"])
    finally:
        sys.path.remove(str(SLAVES))
        sys.modules.pop("Thin", None)
        sys.modules.pop("thin_base", None)
    ours = build_fmu(SLAVES / "Thin.py", out / "ours", project_files=[SLAVES / "thin_base.py"])
    return plain, ours


def test_plain_pythonfmu_build_of_a_thin_adapter_crashes(thin_fmus):
    """The reproducer itself: findClass's extra Py_DECREF frees the module dict of a method-less adapter."""
    plain, _ = thin_fmus
    results = _runs(plain, 2)
    assert all(r.returncode != 0 for r in results), [r.stdout for r in results]


def test_our_build_of_the_same_adapter_exits_cleanly(thin_fmus):
    _, ours = thin_fmus
    results = _runs(ours, RUNS)
    failed = [(r.returncode, r.stderr[-300:]) for r in results if r.returncode != 0]
    assert not failed, f"{len(failed)}/{RUNS} runs failed: {failed[0]}"
    assert {r.stdout.strip() for r in results} == {"ok"}


def test_a_raising_slave_fails_cleanly_and_says_why(tmp_path):
    """An exception in do_step becomes fmi2Discard with a logged reason, not a double free."""
    fmu = build_fmu(SLAVES / "Failing.py", tmp_path)
    results = _runs(fmu, max(2, RUNS // 4))
    assert all(r.returncode == 0 for r in results), results[0].stderr[-500:]
    assert all("fmi2DoStep failed with status 2 (discard)" in r.stdout for r in results), results[0].stdout
    logged = run_isolated("""
        import fmpy
        messages = []
        try:
            fmpy.simulate_fmu(sys.argv[1], stop_time=1.0, output_interval=0.1,
                              logger=lambda *args: messages.append(args[-1]), debug_logging=True)
        except Exception:
            pass
        print([m.decode() for m in messages if b"deliberate failure" in m][0])
        """, str(fmu))
    assert logged.returncode == 0, logged.stderr[-500:]
    assert "do_step: RuntimeError: deliberate failure" in logged.stdout
