"""Fixtures of the robot application's tests: a fresh cache, the robot FMUs built once per session.

With pytest-xdist every worker is its own process with its own session
fixtures: the cache below is one folder for all workers of a run (and of the
next runs on the same sources), and the builds in it are made under a file
lock, so the first worker builds and the others wait for it and use its build.
"""
import hashlib
import os
import shutil
from pathlib import Path

import pytest

from flexlambda.robot import project


@pytest.fixture(scope="session", autouse=True)
def fresh_cache(request):
    """$FLEXLAMBDA_CACHE for the run, and nothing left in the user's cache. It is kept in pytest's
    cache from run to run under the content hash of everything its entries are computed from (the
    package with its C kernel, the SSP files, the FMU sources, the tools, numpy and scipy): a change
    in any of them starts a new, empty cache (one computed by older code must not hide a change),
    while unchanged sources neither build the system nor compute a feedforward table again. Its
    entries are written whole (a temporary file, then a rename), so the xdist workers share it."""
    from importlib.metadata import version

    key = hashlib.sha256(f"{project.system_key()} numpy {version('numpy')} scipy {version('scipy')}".encode())
    caches = Path(request.config.cache.mkdir("flexlambda_cache"))
    cache = caches / key.hexdigest()[:20]
    cache.mkdir(exist_ok=True)
    for stale in caches.iterdir():  # the caches of older sources
        if stale != cache:
            shutil.rmtree(stale, ignore_errors=True)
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


@pytest.fixture(scope="session")
def once_per_run(tmp_path_factory):
    """``once_per_run(name, make)``: the folder that ``make(folder)`` filled, made by the first xdist
    worker that asks for ``name``; the others wait for it and get the same folder. A module fixture
    alone is set up again on each worker that takes one of the module's tests (worksteal splits a
    module), and a whole study is too dear to compute twice."""
    base = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        base = base.parent  # the run's folder, above the workers' own ones
    def once(name: str, make) -> Path:
        folder, done = base / name, base / f"{name}.done"
        with project.file_lock(base / f"{name}.lock"):
            if not done.exists():  # a worker that failed to make it left no mark: the next one tries again
                shutil.rmtree(folder, ignore_errors=True)
                folder.mkdir()
                make(folder)
                done.touch()
        return folder
    return once
