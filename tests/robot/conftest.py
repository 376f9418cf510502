"""Fixtures of the robot application's tests: the feedforward cache, the robot FMUs built once."""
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
    from flexlambda.robot.fmus.build_command import build_all

    out = tmp_path_factory.mktemp("robot_build")
    build_all(out)
    return out


@pytest.fixture(scope="session")
def c_lugre_fmu(tmp_path_factory) -> Path:
    """The native C LuGre friction FMU (source FMU compiled with fmpy's CMake project)."""
    from flexlambda.robot.fmus.c_lugre import build_c_lugre_fmu

    return build_c_lugre_fmu(tmp_path_factory.mktemp("c_lugre"))
