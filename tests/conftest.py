"""Fixtures shared across the suite."""
from pathlib import Path

import pytest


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
