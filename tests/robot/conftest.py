"""Fixtures of the robot application's tests: a fresh cache, the robot FMUs built once per session.

With pytest-xdist every worker is its own process with its own session
fixtures: the cache below is one folder for all workers of a run, and the
builds in it are made under a file lock, so the first worker builds and the
others wait for it and use its build.
"""
import os
from pathlib import Path

import pytest

from flexlambda.robot import project


def _run_dir(tmp_path_factory) -> Path:
    """A folder of this test run shared by its xdist workers (each has its own basetemp below it)."""
    base = tmp_path_factory.getbasetemp()
    return base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base


@pytest.fixture(scope="session", autouse=True)
def fresh_cache(tmp_path_factory, request):
    """$FLEXLAMBDA_CACHE for the run: feedforward tables computed in this run (one cached by older
    code must not hide a change), and nothing left in the user's cache. The built systems, keyed
    by the content hash of everything they are built from, are kept in pytest's cache from run
    to run: unchanged sources are not built again."""
    cache = _run_dir(tmp_path_factory) / "flexlambda-cache"
    cache.mkdir(exist_ok=True)
    systems = Path(request.config.cache.mkdir("flexlambda_systems"))
    try:
        (cache / "systems").symlink_to(systems, target_is_directory=True)
    except FileExistsError:  # another worker made it
        pass
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv(project.CACHE_ENV, str(cache))
        yield cache


@pytest.fixture(scope="session")
def robot_build(fresh_cache) -> Path:
    """The folder of the four robot FMUs and LambdaRobot.ssp: the project's system as
    ``flexlambda run`` builds it on first use (project.default_system)."""
    return project.default_system().parent


@pytest.fixture(scope="session")
def robot_fmus(robot_build) -> dict[str, Path]:
    """component -> FMU of the robot system, and "ssp" -> the archive."""
    from flexlambda.robot.fmus.build_command import COMPONENTS

    fmus = {component: robot_build / f"{adapter}.fmu" for component, (adapter, _) in COMPONENTS.items()}
    return {**fmus, "ssp": robot_build / project.ARCHIVE}


@pytest.fixture(scope="session")
def c_lugre_fmu(request) -> Path:
    """The native C LuGre friction FMU (source FMU compiled with fmpy's CMake project), kept in
    pytest's cache and rebuilt when its sources change (c_lugre.build_c_lugre_fmu's stamp)."""
    from flexlambda.robot.fmus.c_lugre import build_c_lugre_fmu

    folder = Path(request.config.cache.mkdir("flexlambda_c_lugre"))
    with project.file_lock(folder / ".lock"):
        return build_c_lugre_fmu(folder)
