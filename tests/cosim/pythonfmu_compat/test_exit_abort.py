"""pythonfmu 0.7.0's reference and exit-time bugs (see flexlambda/cosim/pythonfmu_compat/wrapper_guard.py) and our work-arounds.

Reproducer: many short runs, each in a fresh process that instantiates, steps
and frees a toy FMU several times and exits; every exit status must be 0.
FLEXLAMBDA_ABORT_RUNS raises the number of runs (200 for the full check).

The exit-time release of a stale static (point 4 of wrapper_guard) aborts only
when the heap happens to be laid out for it, so it is checked directly: after
the master freed a pythonfmu FMU, the copy of the binary that stays loaded
until exit must hold no interpreter guard for its exit hooks to release.
"""
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor

import pytest
from pythonfmu.builder import FmuBuilder

from flexlambda.cosim.fmu.builder import build_fmu
from fmu_helpers import SLAVES, run_isolated

RUNS = int(os.environ.get("FLEXLAMBDA_ABORT_RUNS", "8"))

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


@pytest.mark.slow
def test_plain_pythonfmu_build_of_a_thin_adapter_crashes(thin_fmus):
    """The reproducer itself: findClass's extra Py_DECREF frees the module dict of a method-less adapter."""
    plain, _ = thin_fmus
    results = _runs(plain, 2)
    assert all(r.returncode != 0 for r in results), [r.stdout for r in results]


@pytest.mark.slow
def test_our_build_of_the_same_adapter_exits_cleanly(thin_fmus):
    _, ours = thin_fmus
    results = _runs(ours, RUNS)
    failed = [(r.returncode, r.stderr[-300:]) for r in results if r.returncode != 0]
    assert not failed, f"{len(failed)}/{RUNS} runs failed: {failed[0]}"
    assert {r.stdout.strip() for r in results} == {"ok"}


@pytest.mark.slow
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


# pythonfmu 0.7.0's `static std::shared_ptr<PyState> pyState` (an anonymous namespace in PySlaveInstance.cpp).
PYSTATE_SYMBOL = b"_ZN12_GLOBAL__N_17pyStateE"

GUARDS_LEFT_AT_EXIT = """
import ctypes, struct, sys
from pathlib import Path
import pythonfmu

def symbol_offset(path, name):
    \"\"\"st_value of a local symbol from an ELF64 file's .symtab (None when stripped).\"\"\"
    data = Path(path).read_bytes()
    shoff, = struct.unpack_from("<Q", data, 0x28)
    shentsize, shnum = struct.unpack_from("<HH", data, 0x3A)
    sections = [struct.unpack_from("<IIQQQQIIQQ", data, shoff + i * shentsize) for i in range(shnum)]
    for _, kind, _, _, offset, size, link, _, _, entsize in sections:
        if kind == 2:  # SHT_SYMTAB
            strings = sections[link][4]
            for pos in range(offset, offset + size, entsize):
                name_at, _, _, _, value, _ = struct.unpack_from("<IBBHQQ", data, pos)
                start = strings + name_at
                if data[start:data.index(b"\\0", start)] == name:
                    return value
    return None

export = Path(pythonfmu.__file__).parent / "resources" / "binaries" / "linux64" / "libpythonfmu-export.so"
offset = symbol_offset(export, SYMBOL)
if offset is None:
    print("stripped", flush=True)
    sys.exit(0)

path, how = sys.argv[1], sys.argv[2]
if how == "master":
    from flexlambda.cosim.master.fmu_component import LocalFMU
    fmu = LocalFMU("x", path)
    fmu.instantiate()
    fmu.setup_experiment(0.0)
    fmu.enter_initialization_mode()
    fmu.exit_initialization_mode()
    fmu.do_step(0.0, 0.1)
    fmu.terminate()
    fmu.free()
else:  # fmpy's own free: fmi2FreeInstance, then dlclose
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    md = read_model_description(path)
    unzipped = extract(path)
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName="x")
    if how == "slashes-exit":
        # as Ecos and the FMU container do: the binary loaded from /tmp/..., the resources
        # passed as file:////tmp/... (so the slave is told //tmp/.../resources)
        fmu.unzipDirectory = "/" + str(unzipped)
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    fmu.doStep(0.0, 0.1)
    fmu.terminate()
    fmu.freeInstance()
    if how == "slashes-exit":  # and, as those hosts do, the extracted FMU removed before the exit
        import shutil
        shutil.rmtree(unzipped)
    if how in ("fmpy-exit", "slashes-exit"):  # what the interpreter's exit runs first, before the C++ static destructors
        import atexit
        atexit._run_exitfuncs()

# The binaries still mapped after their dlclose, with their load address.
bases = {}
for line in open("/proc/self/maps"):
    fields = line.split()
    if len(fields) >= 6 and "/binaries/linux64/" in line and int(fields[2], 16) == 0:
        bases.setdefault(" ".join(fields[5:]), int(fields[0].split("-")[0], 16))
left = [name for name, base in bases.items() if ctypes.string_at(base + offset, 16) != bytes(16)]
print(len(bases), len(left), flush=True)
""".replace("SYMBOL", repr(PYSTATE_SYMBOL))


def _guards_left(fmu, how):
    result = subprocess.run([sys.executable, "-c", GUARDS_LEFT_AT_EXIT, str(fmu), how], capture_output=True,
                            text=True, timeout=120)
    if result.stdout.strip() == "stripped":
        pytest.skip("pythonfmu's binary has no symbol table to find its static guard in")
    assert result.stdout.strip(), result.stderr[-500:]
    still_loaded, with_guard = map(int, result.stdout.split())
    return still_loaded, with_guard


@pytest.fixture(scope="module")
def without_launcher(integrator_fmu, tmp_path_factory):
    """The Integrator FMU with pythonfmu's binary where the launcher was (as pythonfmu alone ships it)."""
    import zipfile

    out = tmp_path_factory.mktemp("without_launcher") / integrator_fmu.name
    with zipfile.ZipFile(integrator_fmu) as zin, zipfile.ZipFile(out, "w") as zout:
        names = zin.namelist()
        for name in names:
            if name.endswith((".needs", ".pythonfmu.so")):
                continue
            wrapped = name[:-len(".so")] + ".pythonfmu.so"
            zout.writestr(name, zin.read(wrapped if wrapped in names else name))
    return out


def test_fmpy_leaves_a_stale_guard_in_the_binary_that_outlives_dlclose(without_launcher):
    """The hazard: the first pythonfmu binary of a process stays loaded (its STB_GNU_UNIQUE symbols make
    it undeletable) and keeps its interpreter guard until the exit hooks release it twice."""
    still_loaded, with_guard = _guards_left(without_launcher, "fmpy")
    assert (still_loaded, with_guard) == (1, 1)


def test_our_launcher_empties_the_guard_at_the_last_free_in_any_host(integrator_fmu):
    """fmpy's own free, no exit hook run: the launcher in front of the wrapper (launcher.py) reset it."""
    still_loaded, with_guard = _guards_left(integrator_fmu, "fmpy")
    assert (still_loaded, with_guard) == (1, 0)


def test_the_master_releases_the_guard_before_it_unloads_the_binary(integrator_fmu):
    still_loaded, with_guard = _guards_left(integrator_fmu, "master")
    assert (still_loaded, with_guard) == (1, 0)


def test_in_any_python_host_our_fmu_releases_the_guard_when_the_interpreter_exits(without_launcher):
    """fmpy (or libcosimpy) without our master: the slave registered the release at instantiation,
    and the interpreter's exit functions run it before the C++ static destructors (shown without the
    launcher, which would have reset it already)."""
    still_loaded, with_guard = _guards_left(without_launcher, "fmpy-exit")
    assert (still_loaded, with_guard) == (1, 0)


def test_the_exit_release_finds_the_binary_however_the_host_spelled_the_resources_path(without_launcher):
    """Hosts that pass file:////tmp/... resource URIs (Ecos, fmu-manipulation-toolbox's container) tell the
    slave //tmp/...; the binary is loaded as /tmp/..., and the release must still find it."""
    still_loaded, with_guard = _guards_left(without_launcher, "slashes-exit")
    assert (still_loaded, with_guard) == (1, 0)
