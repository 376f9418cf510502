"""The robot's four FMUs in a host that is not a Python process, started with an empty environment.

tests/data/c_host/fmi2_host.c loads each FMU's binary, instantiates, steps,
frees, unloads and exits (see tests/cosim/pythonfmu_compat/test_launcher.py
for the messages when the FMU's Python is missing). pythonfmu's own binary,
with libpython preloaded, starts the interpreter itself and finalizes it at
exit, which segfaults in scipy's module teardown (Py_FinalizeEx, every run
here); the launcher starts it and never finalizes it.
"""
import shutil
import sys
import sysconfig
from pathlib import Path

import pytest
from fmpy import read_model_description

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "cosim"))

from c_host import CHost, extract

if not sys.platform.startswith("linux"):
    pytest.skip("the launcher is built for Linux", allow_module_level=True)

RUNS = 3
LIBPYTHON = Path(sysconfig.get_config_var("LIBDIR") or "/") / (sysconfig.get_config_var("INSTSONAME") or "-")
# file -> steps of 1 ms (the Controller alone: on its input start values, the robot at rest)
FMUS = {"LambdaRobot": 100, "LuGreFriction": 100, "EndEffectorLoad": 100, "Controller": 100}

pytestmark = pytest.mark.skipif(not LIBPYTHON.is_file(), reason="this Python has no shared libpython")


@pytest.fixture(scope="module")
def host(request):
    return CHost.compile(Path(request.config.cache.mkdir("flexlambda_c_host")))


@pytest.fixture(scope="module")
def unpacked(robot_build, tmp_path_factory):
    out = tmp_path_factory.mktemp("robot_unpacked")
    return {name: extract(robot_build / f"{name}.fmu", out / name) for name in FMUS}


@pytest.mark.slow
@pytest.mark.parametrize("name", FMUS)
def test_each_robot_fmu_runs_and_exits_cleanly(host, unpacked, name):
    runs = [host.run(unpacked[name], steps=FMUS[name], step=1e-3) for _ in range(RUNS)]
    assert [r.returncode for r in runs] == [0] * RUNS, runs[0].stderr[-800:]
    assert all("host: done" in r.stdout for r in runs)


def test_the_controller_alone_commands_what_the_robot_at_rest_needs(host, unpacked):
    """Its inputs' start values are the robot at rest in its start pose: before the motion starts
    (0.1 s in, the motion starts at t_m = 0.2 s) the command holds the robot there, with next to no
    force (the feedforward's peak is 23 N; on all-zero inputs the laws commanded tens of kN)."""
    variables = read_model_description(str(unpacked["Controller"])).modelVariables
    vr = {v.name: v.valueReference for v in variables}
    run = host.run(unpacked["Controller"], steps=100, step=1e-3, vrs=(vr["u1"], vr["u2"]))
    assert run.returncode == 0 and "host: done" in run.stdout, run.stderr[-800:]
    u = run.values()
    assert abs(u[vr["u1"]]) < 0.05 and abs(u[vr["u2"]]) < 0.05, u


@pytest.mark.slow
def test_pythonfmus_own_binary_crashes_at_exit_where_the_launcher_does_not(host, unpacked, tmp_path):
    """The finalization crash the launcher avoids. Whether pythonfmu's own binary crashes depends on
    the heap's layout (the folder's name, what Python compiles and caches), so it runs from eight
    folders of different name lengths, each with an empty cache (the plant then imports scipy for its
    modal reduction): every run makes all its FMI calls, and the exit crashes in Py_FinalizeEx in
    some of them (a segfault, or glibc aborting on the heap it corrupted)."""
    codes = []
    for k in range(8):
        copy = tmp_path / ("d" * (7 * k + 1))
        shutil.copytree(unpacked["LambdaRobot"], copy)
        run = host.run(copy, steps=1, binary="LambdaRobot.pythonfmu.so",
                       env={"LD_PRELOAD": str(LIBPYTHON), "FLEXLAMBDA_CACHE": str(tmp_path / f"cache{k}")})
        assert "host: done" in run.stdout  # every FMI call succeeded ...
        codes.append(run.returncode)
    assert set(codes) <= {0, -11, -6} and set(codes) & {-11, -6}, codes  # ... and exits crashed