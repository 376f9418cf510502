"""Fixtures shared across the suite."""
import os

# One BLAS thread in this process and every child it starts, before numpy loads: the
# modal reduction's LAPACK calls then round the same way everywhere. Dask sets these
# variables in the process that starts a cluster, so without this a test that compares
# an FMU in a child process with the library here to 1e-12 passed or failed depending
# on whether a sweep test had run before it (2.4e-12 apart).
for _variable in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "OMP_NUM_THREADS"):
    os.environ.setdefault(_variable, "1")

from pathlib import Path  # noqa: E402

import pytest  # noqa: E402


@pytest.fixture(scope="session", autouse=True)
def fresh_feedforward_cache(tmp_path_factory):
    """Feedforward tables computed in this session: one cached by older code must not hide a change
    (and the suite leaves nothing in the user's cache)."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("FLEXLAMBDA_CACHE", str(tmp_path_factory.mktemp("ff-cache")))
        yield


@pytest.fixture(scope="session")
def robot_build(tmp_path_factory) -> Path:
    """The four robot FMUs and LambdaRobot.ssp, built once per test session; returns the folder."""
    from flexlambda.fmu.build_command import build_all

    out = tmp_path_factory.mktemp("robot_build")
    build_all(out)
    return out


@pytest.fixture(scope="session")
def c_lugre_fmu(tmp_path_factory) -> Path:
    """The native C LuGre friction FMU (source FMU compiled with fmpy's CMake project)."""
    from flexlambda.fmu.c_lugre import build_c_lugre_fmu

    return build_c_lugre_fmu(tmp_path_factory.mktemp("c_lugre"))


def pytest_sessionfinish(session, exitstatus):
    # Tests that drive pythonfmu FMUs through fmpy directly leave the guard of the
    # never-unloaded first binary in place (fmu/wrapper_guard.py, point 4): release it,
    # so this process does not abort at exit after a green run.
    from flexlambda.cosim.fmu_component import release_loaded_pythonfmu_binaries

    release_loaded_pythonfmu_binaries()
