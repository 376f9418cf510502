"""Where the project's own files are: the SSP sources, the FMU adapters, the built system.

The robot application's defaults (the system ``flexlambda run`` runs without
``--ssp``, the parameter sets, the adapters ``flexlambda build`` builds) are
found here and nowhere else, in a checkout or in an installed copy:

- in a checkout (also an editable install) they are the repository's ``ssp/``
  and ``fmus/``, where users edit them;
- a wheel carries a copy of both in the data folder ``flexlambda_project/``
  beside the package (setup.py puts it there): beside, not inside, because the
  FMU builder bundles every file of the package into each FMU.

The built system lives in the user's cache (``$FLEXLAMBDA_CACHE``, else
``~/.cache/flexlambda``), one folder per content hash of everything the build
reads, so a changed source, library or tool version gets a fresh build and an
unchanged one is built once.
"""
from __future__ import annotations

import hashlib
import os
import platform
import shutil
import sys
import tempfile
from contextlib import contextmanager
from pathlib import Path

from ..cosim.errors import UserError
from .cache import CACHE_ENV, cache_dir  # noqa: F401  (part of where the project's files are)

SYSTEM_FILE = "LambdaRobot.ssd"
ARCHIVE = "LambdaRobot.ssp"
SSP_ENV = "FLEXLAMBDA_SSP_DIR"
INSTALLED_DATA = "flexlambda_project"  # setup.py's PROJECT_DATA
KEPT_BUILDS = 4  # the newest builds kept in the cache; older ones (older sources) are removed

_PACKAGE_DIR = Path(__file__).resolve().parents[1]  # .../flexlambda


def _checkout() -> Path | None:
    """The repository this package is imported from, if it is (src/flexlambda in a checkout)."""
    root = _PACKAGE_DIR.parents[1]
    if (root / "pyproject.toml").is_file() and (root / "ssp" / SYSTEM_FILE).is_file():
        return root
    return None


def project_files() -> Path:
    """The folder that holds ``ssp/`` and ``fmus/``: the checkout, or the installed data folder."""
    root = _checkout()
    if root is not None:
        return root
    installed = _PACKAGE_DIR.parent / INSTALLED_DATA
    if (installed / "ssp" / SYSTEM_FILE).is_file():
        return installed
    raise UserError(f"cannot find the project's ssp/ and fmus/ (neither a checkout around {_PACKAGE_DIR} "
                    f"nor {installed}; set {SSP_ENV} for the parameter sets)")


def ssp_dir() -> Path:
    """The folder of LambdaRobot.ssd and the parameter sets (*.ssv); ``$FLEXLAMBDA_SSP_DIR`` overrides it."""
    env = os.environ.get(SSP_ENV)
    if env:
        return Path(env)
    return project_files() / "ssp"


def fmus_dir() -> Path:
    """The folder of the FMU adapters (Controller.py, ...) and the C sources (c/)."""
    return project_files() / "fmus"


def _build_inputs(ssp: Path, fmus: Path) -> list[tuple[str, Path]]:
    """(label, file) of every source file ``flexlambda build`` reads, in a stable order."""
    files = [(f"ssp/{p.name}", p) for p in sorted(ssp.glob("*.ss[dv]"))]
    files += [(f"fmus/{p.name}", p) for p in sorted(fmus.glob("*.py"))]
    # the native FMUs' shells and blocks, and the C friction's sources they compile
    files += [(f"fmus/{p.relative_to(fmus).as_posix()}", p) for p in sorted(fmus.glob("native/*.[ch]"))]
    files += [(f"fmus/{p.relative_to(fmus).as_posix()}", p) for p in sorted(fmus.glob("c/*/sources/*.[ch]"))]
    return files


def system_key(ssp: Path | None = None, fmus: Path | None = None) -> str:
    """The content hash of a build: the SSP sources, the adapters, the bundled package, the tools.

    Hashing reads every file of the package; the key of files whose names, sizes and
    modification times were seen before is read from the cache's index instead (a
    file changed in place keeps neither its modification time nor, mostly, its size).
    """
    ssp, fmus = ssp or ssp_dir(), fmus or fmus_dir()
    index = cache_dir() / "system-keys" / _fingerprint(ssp, fmus)
    try:
        key = index.read_text()
        if len(key) == 64 and all(c in "0123456789abcdef" for c in key):
            return key
    except OSError:
        pass
    key = _content_key(ssp, fmus)
    try:
        index.parent.mkdir(parents=True, exist_ok=True)
        staging = index.with_name(f".{index.name}.{os.getpid()}")
        staging.write_text(key)
        os.replace(staging, index)
        _prune(index.parent, keep=index, kept=4 * KEPT_BUILDS)
    except OSError:
        pass  # a read-only cache: the key is computed again next time
    return key


def _content_key(ssp: Path, fmus: Path) -> str:
    from importlib.metadata import version

    from ..cosim.fmu.bundle import content_hash, package_root

    digest = hashlib.sha256()
    tools = (sys.version, platform.machine(), platform.system(), version("pythonfmu"), version("fmpy"))
    digest.update(repr(tools).encode() + b"\0")
    digest.update(content_hash(package_root()).encode() + b"\0")
    for label, path in _build_inputs(ssp, fmus):
        digest.update(label.encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()


def _fingerprint(ssp: Path, fmus: Path) -> str:
    """A hash of the names, sizes and modification times of what ``_content_key`` reads: the build
    inputs, every file of the package, the tools' installed modules."""
    import importlib.util

    # Plain strings, not Paths: a run without --ssp does this for some 180 files.
    files = [str(path) for _, path in _build_inputs(ssp, fmus)]
    for parent, dirs, names in os.walk(_PACKAGE_DIR):
        dirs[:] = sorted(d for d in dirs if d != "__pycache__")
        files += [os.path.join(parent, name) for name in sorted(names)]
    for tool in ("pythonfmu", "fmpy"):
        spec = importlib.util.find_spec(tool)
        files.append(str(Path(spec.origin if spec is not None and spec.origin else tool)))
    digest = hashlib.sha256(repr((sys.version, platform.machine(), platform.system())).encode())
    for path in files:
        try:
            status = os.stat(path)
            digest.update(f"{path}\0{status.st_size}\0{status.st_mtime_ns}\0".encode())
        except OSError:
            digest.update(f"{path}\0missing\0".encode())
    return digest.hexdigest()[:32]


@contextmanager
def file_lock(lock_file: Path):
    """Hold an exclusive lock on ``lock_file`` (POSIX; elsewhere the atomic rename alone keeps a build whole)."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        yield
        return
    with open(lock_file, "a") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def default_system(flavour: str = "python") -> Path:
    """The project's system as an .ssp archive, built from its sources on first use into the cache;
    ``flavour`` picks the FMUs: python, or the native twins (native: FMI 2.0, fmi3: FMI 3.0), built
    into the build's folder of that name when first asked for (fmus/build_command.py).

    The build goes into a temporary folder beside its final place and is renamed
    into place when complete, so a reader never sees half a build; a lock makes a
    second process that wants the same build wait for the first instead of
    building it again.
    """
    ssp, fmus = ssp_dir(), fmus_dir()
    if not (ssp / SYSTEM_FILE).is_file():
        raise UserError(f"{ssp / SYSTEM_FILE}: no such system structure")
    key = system_key(ssp, fmus)[:20]
    systems = cache_dir() / "systems"
    folder = systems / key
    archive = folder / ARCHIVE
    if flavour != "python":
        return _native_system(flavour, default_system(), ssp)
    if archive.is_file():
        return archive
    try:
        systems.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"cannot create the cache {systems}: {exc.strerror} (set {CACHE_ENV})") from None
    with file_lock(systems / f".{key}.lock"):
        if archive.is_file():  # built by another process while this one waited
            return archive
        from .fmus.build_command import build_all

        print(f"flexlambda: building the project's system (first use of these sources) into {folder} ...",
              file=sys.stderr, flush=True)
        staging = Path(tempfile.mkdtemp(prefix=f".{key}-", dir=systems))
        try:
            build_all(staging, fmus, ssp, native=False)
            try:
                os.rename(staging, folder)  # atomic; fails if another process put it there first
            except OSError:
                if not archive.is_file():
                    raise
        finally:
            shutil.rmtree(staging, ignore_errors=True)
        _prune(systems, keep=folder)
    return archive


def _native_system(flavour: str, python_archive: Path, ssp: Path) -> Path:
    """FOLDER/FLAVOUR/LambdaRobot.ssp beside the Python system of ``python_archive``, built when missing."""
    from .fmus.build_command import COMPONENTS, build_flavour

    folder = python_archive.parent
    archive = folder / flavour / ARCHIVE
    if archive.is_file():
        return archive
    with file_lock(folder.parent / f".{folder.name}-{flavour}.lock"):
        if archive.is_file():
            return archive
        print(f"flexlambda: building the {flavour} FMUs into {folder / flavour} ...", file=sys.stderr, flush=True)
        staging = Path(tempfile.mkdtemp(prefix=f".{flavour}-", dir=folder))
        try:
            python_fmus = {component: folder / f"{adapter}.fmu" for component, (adapter, _) in COMPONENTS.items()}
            build_flavour(flavour, python_fmus, staging, ssp, tool_archives=False)
            os.rename(staging / flavour, folder / flavour)
        finally:
            shutil.rmtree(staging, ignore_errors=True)
    return archive


def _prune(folder: Path, keep: Path, kept: int = KEPT_BUILDS) -> None:
    """Remove all but the newest ``kept`` builds or keys (never ``keep``, never one in progress)."""
    entries = sorted((p for p in folder.iterdir() if not p.name.startswith(".") and p != keep),
                     key=lambda p: p.stat().st_mtime, reverse=True)
    for old in entries[kept - 1:]:
        if old.is_dir():
            shutil.rmtree(old, ignore_errors=True)
        else:
            old.unlink(missing_ok=True)
