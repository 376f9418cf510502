"""Give a pythonfmu FMU a binary that says what it needs in a host that is not a Python process.

pythonfmu's binary expects an interpreter in the process: in a C or C++ host
it fails with ``undefined symbol: _Py_NoneStruct``, with libpython preloaded
but no usable Python it dies in ``Py_Initialize`` (``No module named
'encodings'``) or fails an import silently, and once it has started the
interpreter itself its guard finalizes it at exit, which segfaults in scipy's
module teardown (gdb: ``Py_FinalizeEx`` from ``PyState::Worker``).

So the builder ships a launcher (kernel/fmu_launcher.c, compiled with the
package) as ``binaries/<platform>/<model>.so`` and pythonfmu's binary beside it
as ``<model>.pythonfmu.so``; ``<model>.needs`` records what the FMU needs: the
build's libpython (soname and path), the Python version and the third-party
packages its modules import. The launcher forwards every FMI function; before
the first instantiation it finds or loads libpython, starts the interpreter
when nobody has (and never finalizes it), imports those packages, and
otherwise fails the instantiation with one line through the FMI logger and
stderr. In a Python host it only forwards.
"""
from __future__ import annotations

import ast
import importlib.metadata
import sys
import sysconfig
from pathlib import Path, PurePosixPath

WRAPPED_SUFFIX = ".pythonfmu.so"
NEEDS_SUFFIX = ".needs"
# Overrides where the launcher loads libpython from (its C source reads the same name).
LIBPYTHON_ENV = "FLEXLAMBDA_LIBPYTHON"


def launcher_binary() -> Path | None:
    """The compiled launcher of this package, None where it was not built (not Linux, no compiler)."""
    found = sorted(Path(__file__).parent.glob("_fmu_launcher*.so"))
    return found[0] if found else None


def _module_name(entry: str) -> str | None:
    """``resources/a/b.py`` -> ``a.b``; ``resources/a/__init__.py`` -> ``a``."""
    path = PurePosixPath(entry)
    if path.parts[0] != "resources" or path.suffix != ".py":
        return None
    parts = list(path.with_suffix("").parts[1:])
    if parts and parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts) or None


def _imports(source: bytes, module: str, is_package: bool) -> set[str]:
    """Absolute names of every module ``module`` imports anywhere in its source (functions too)."""
    try:
        tree = ast.parse(source)
    except SyntaxError:
        return set()
    names = set()
    package = module if is_package else module.rpartition(".")[0]
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[:len(package.split(".")) - node.level + 1] if package else []
                base = ".".join(base + ([node.module] if node.module else []))
            else:
                base = node.module or ""
            names.add(base)
            names.update(f"{base}.{alias.name}" for alias in node.names)
    return {name for name in names if name}


def imported_packages(entries: dict[str, bytes], start: str) -> list[str]:
    """The top-level names of the modules outside the archive and the standard library that the
    module ``start`` reaches through the archive's own modules, sorted."""
    modules = {}
    for entry, data in entries.items():
        name = _module_name(entry)
        if name is not None:
            modules[name] = (data, entry.endswith("__init__.py"))
    bundled_tops = {name.split(".")[0] for name in modules}
    seen, todo, outside = set(), [start], set()
    while todo:
        module = todo.pop()
        if module in seen or module not in modules:
            continue
        seen.add(module)
        data, is_package = modules[module]
        for name in _imports(data, module, is_package):
            top = name.split(".")[0]
            if top in bundled_tops:
                parts = name.split(".")
                todo += [".".join(parts[:i]) for i in range(1, len(parts) + 1)]
            elif top not in sys.stdlib_module_names and top != "__future__":
                outside.add(top)
    return sorted(outside)


def _versions(tops: list[str]) -> list[tuple[str, str]]:
    """(distribution, version) of each importable top-level name; names nothing provides are dropped
    (optional imports guarded in the code)."""
    providers = importlib.metadata.packages_distributions()
    found = []
    for top in tops:
        for distribution in providers.get(top, [])[:1]:
            try:
                found.append((top, importlib.metadata.version(distribution)))
            except importlib.metadata.PackageNotFoundError:
                pass
    return found


def needs_text(entries: dict[str, bytes], wrapped: str) -> str:
    """The ``.needs`` file of an FMU whose slave module the archive's resources/slavemodule.txt names."""
    start = entries.get("resources/slavemodule.txt", b"").decode().strip()
    packages = _versions(imported_packages(entries, start)) if start else []
    soname = sysconfig.get_config_var("INSTSONAME") or ""
    libdir = sysconfig.get_config_var("LIBDIR") or ""
    path = Path(libdir) / soname if soname and libdir else None
    lines = {
        "wrapped": wrapped,
        "libpython": soname if sysconfig.get_config_var("Py_ENABLE_SHARED") else "",
        "libpython_path": str(path) if path is not None and path.is_file() else "",
        "python": f"{sys.version_info.major}.{sys.version_info.minor}",
        "packages": ", ".join(f"{name} {version}" for name, version in packages),
        "modules": " ".join(name for name, _ in packages),
    }
    return "".join(f"{key}={value}\n" for key, value in lines.items())


def with_launcher(entries: dict[str, bytes], model_identifier: str) -> dict[str, bytes]:
    """The archive's entries with the launcher in front of pythonfmu's Linux binary (unchanged
    where there is no launcher to ship or no such binary)."""
    launcher = launcher_binary()
    from fmpy import platform

    binary = f"binaries/{platform}/{model_identifier}.so"
    if launcher is None or not platform.startswith("linux") or binary not in entries:
        return entries
    stem = binary[:-len(".so")]
    wrapped = f"{stem}{WRAPPED_SUFFIX}"
    entries = dict(entries)
    entries[wrapped] = entries.pop(binary)
    entries[binary] = launcher.read_bytes()
    entries[f"{stem}{NEEDS_SUFFIX}"] = needs_text(entries, PurePosixPath(wrapped).name).encode()
    return entries
