"""Test FMUs written in C (tests/data/c_fmus), compiled once per source version with fmpy's builder."""
import fcntl
import hashlib
import shutil
import sys
from pathlib import Path

import pytest

# The core's test helpers (cosim_ssd, fmu_helpers) beside this file, for the tests in every subfolder.
sys.path.insert(0, str(Path(__file__).parent))

from flexlambda.cosim.fmu.archive import zip_folder

C_FMUS = Path(__file__).resolve().parents[1] / "data" / "c_fmus"
MODELS = {"Mass": "mass.c", "SpringDamper": "spring_damper.c", "Gain": "gain.c", "FaultyMass": "faulty_mass.c"}


def _build(model: str, out: Path, patch: dict[str, str] | None = None) -> Path:
    from fmpy.build import build_platform_binary

    source_dir = C_FMUS / model
    description = (source_dir / "modelDescription.xml").read_text()
    for old, new in (patch or {}).items():
        assert old in description, f"patch target {old!r} not in {model}"
        description = description.replace(old, new)
    unzip = out.with_suffix(".src")
    shutil.rmtree(unzip, ignore_errors=True)
    (unzip / "sources").mkdir(parents=True)
    (unzip / "modelDescription.xml").write_text(description)
    shutil.copy(source_dir / MODELS[model], unzip / "sources")
    shutil.copy(C_FMUS / "common" / "fmu_common.h", unzip / "sources")
    build_platform_binary(unzip, build_dir=None)
    zip_folder(unzip, out)
    shutil.rmtree(unzip)
    return out


class CFMUs:
    """Builds (or finds in the pytest cache) a C test FMU, optionally with its modelDescription patched."""

    def __init__(self, cache_dir: Path):
        self.cache_dir = cache_dir

    def __call__(self, model: str, patch: dict[str, str] | None = None) -> Path:
        digest = hashlib.sha1()
        for file in (C_FMUS / model / "modelDescription.xml", C_FMUS / model / MODELS[model],
                     C_FMUS / "common" / "fmu_common.h"):
            digest.update(file.read_bytes())
        digest.update(repr(sorted((patch or {}).items())).encode())
        out = self.cache_dir / f"{model}-{digest.hexdigest()[:12]}.fmu"
        if not out.exists():
            with open(out.with_suffix(".lock"), "a") as lock:
                fcntl.flock(lock, fcntl.LOCK_EX)  # another xdist worker building it: wait for its build
                if not out.exists():
                    _build(model, out.with_suffix(".tmp.fmu"), patch).rename(out)
        return out


@pytest.fixture(scope="session")
def c_fmu(request):
    return CFMUs(Path(request.config.cache.mkdir("flexlambda_c_fmus")))


@pytest.fixture(scope="session")
def integrator_fmu(request) -> Path:
    """The Integrator test slave (slaves/Integrator.py) as a pythonfmu FMU, built once per content of what
    it is built from (the package with its launcher's C source, the slave, pythonfmu, Python) and kept in
    pytest's cache; the xdist workers take a lock, so the first builds and the others use its build."""
    from importlib.metadata import version

    from fmu_helpers import SLAVES

    from flexlambda.cosim.fmu.bundle import content_hash, package_root
    from flexlambda.cosim.fmu.builder import build_fmu

    source = SLAVES / "Integrator.py"
    key = hashlib.sha256(f"{content_hash(package_root())} {version('pythonfmu')} {sys.version}".encode()
                         + source.read_bytes()).hexdigest()[:16]
    builds = Path(request.config.cache.mkdir("flexlambda_integrator"))
    with open(builds / ".lock", "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # released when the file closes
        done = builds / key
        if not done.is_dir():
            for old in builds.iterdir():  # builds of older sources, or one cut short
                if old.is_dir():
                    shutil.rmtree(old)
            build_fmu(source, builds / f"{key}.tmp")
            (builds / f"{key}.tmp").rename(done)
        return next(done.glob("*.fmu"))


@pytest.fixture(autouse=True)
def without_the_application():
    """Every core test runs with the robot application out of reach (tests/core_guard.py)."""
    from core_guard import guarded

    with guarded() as guard:
        yield
    assert not guard.leaked, f"a core test imported the application: {', '.join(guard.leaked)}"
