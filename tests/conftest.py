"""Fixtures shared across the suite."""
import os

# One BLAS thread in this process and every child it starts, before numpy loads: the
# modal reduction's LAPACK calls then round the same way everywhere. Dask sets these
# variables in the process that starts a cluster, so without this a test that compares
# an FMU in a child process with the library here to 1e-12 passed or failed depending
# on whether a sweep test had run before it (2.4e-12 apart).
for _variable in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "OMP_NUM_THREADS"):
    os.environ.setdefault(_variable, "1")

import select  # noqa: E402
import signal  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

import pytest  # noqa: E402


# Servers in child processes that never outlive a test: every one listens on 127.0.0.1
# with ``--port 0`` and announces the port it got on its first stdout line, so no port is
# guessed and none is left behind.
class Server:
    def __init__(self, process: subprocess.Popen, address: str, log: Path):
        self.process, self.address, self.log = process, address, log

    def log_text(self) -> str:
        return self.log.read_text()

    def signal(self, sig) -> None:
        self.process.send_signal(sig)


class Servers:
    """Starts ``flexlambda serve`` / ``hil-emulator`` children and kills them all at the end."""

    def __init__(self, tmp_path: Path):
        self.tmp_path = tmp_path
        self.started: list[subprocess.Popen] = []

    def start(self, *args: str) -> Server:
        log = self.tmp_path / f"server{len(self.started)}.log"
        process = subprocess.Popen([sys.executable, "-m", "flexlambda.cli", *args, "--port", "0"],
                                   stdout=subprocess.PIPE, stderr=log.open("w"), text=True)
        self.started.append(process)
        ready, _, _ = select.select([process.stdout], [], [], 30.0)
        line = process.stdout.readline().strip() if ready else ""
        if not line.startswith("remote://127.0.0.1:"):
            raise RuntimeError(f"the server did not start: {line!r} {log.read_text()}")
        return Server(process, line, log)

    def close(self) -> None:
        for process in self.started:
            if process.poll() is None:
                try:
                    process.send_signal(signal.SIGCONT)  # a stopped child cannot die otherwise
                    process.kill()
                except ProcessLookupError:
                    pass
            process.wait(timeout=10)
            process.stdout.close()


@pytest.fixture
def servers(tmp_path):
    pool = Servers(tmp_path)
    yield pool
    pool.close()


@pytest.fixture(scope="module")
def module_servers(tmp_path_factory):
    """Servers shared by the tests of one module, for cases that each leave the server as they found it."""
    pool = Servers(tmp_path_factory.mktemp("servers"))
    yield pool
    pool.close()



# The longest modules first. The xdist workers (scripts/test) each take one half of the collection
# in order and, once idle, the end of the other's queue: with the modules ordered by what their
# selected tests took in the last runs (kept in pytest's cache), both start on the long end-to-end
# modules and finish on short tests together, instead of one waiting for the other's last long
# test. A module's tests stay together, so its module fixtures are set up once per worker.
DURATIONS = "flexlambda/durations"
UNKNOWN_SECONDS = {True: 5.0, False: 0.2}  # a test not timed yet: slow-marked or not


def pytest_configure(config):
    if getattr(config, "cache", None) is None:  # the builds (FMUs, C hosts, the wheel) are kept there
        raise pytest.UsageError("the suite keeps its builds in pytest's cache: run it without -p no:cacheprovider")


def pytest_collection_modifyitems(config, items):
    known = config.cache.get(DURATIONS, {})
    totals: dict[str, float] = {}
    for item in items:
        seconds = known.get(item.nodeid, UNKNOWN_SECONDS[item.get_closest_marker("slow") is not None])
        totals[item.nodeid.split("::")[0]] = totals.get(item.nodeid.split("::")[0], 0.0) + seconds
    items.sort(key=lambda item: -totals[item.nodeid.split("::")[0]])  # stable: in-module order kept


_timed: dict[str, float] = {}


def pytest_runtest_logreport(report):
    _timed[report.nodeid] = _timed.get(report.nodeid, 0.0) + report.duration  # setup, call and teardown


def pytest_sessionfinish(session, exitstatus):
    # Tests that drive pythonfmu FMUs through fmpy directly leave the guard of the
    # never-unloaded first binary in place (cosim/pythonfmu_compat/wrapper_guard.py, point 4): release it,
    # so this process does not abort at exit after a green run.
    from flexlambda.cosim.master.fmu_component import release_loaded_pythonfmu_binaries

    release_loaded_pythonfmu_binaries()
    # The controller (or a run without xdist) keeps the durations; a worker's would be half of them.
    if session.config.cache is not None and _timed and not os.environ.get("PYTEST_XDIST_WORKER"):
        session.config.cache.set(DURATIONS, {**session.config.cache.get(DURATIONS, {}), **_timed})
