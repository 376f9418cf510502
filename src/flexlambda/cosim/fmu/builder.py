"""Build a good-citizen FMU from a pythonfmu slave source.

:func:`build_fmu` runs pythonfmu's builder on the adapter, with the
modules of the flexlambda package it imports bundled under their private
name (``bundle``), then
rewrites the archive: a completed modelDescription.xml (``model_description``),
byte-compiled modules, the slave module under a name of its own, and the
work-around for pythonfmu 0.7.0's reference bug (``wrapper_guard``), and on
Linux a launcher in front of pythonfmu's binary that says what the FMU needs in
a host that is not a Python process (``pythonfmu_compat.launcher``). The
result must pass fmpy's validation, or the build fails.
"""
from __future__ import annotations

import hashlib
import importlib
import inspect
import sys
import tempfile
import zipfile
from pathlib import Path
from typing import Iterable

from ..errors import UserError
from .bundle import (adapter_entries, bundled_files, compile_package, copy_package, package_root,
                     private_name, rewrite_imports)
from .model_description import Declarations, complete_model_description
from ..pythonfmu_compat import wrapper_guard
from ..pythonfmu_compat.launcher import with_launcher
from ..pythonfmu_compat.wrapper_guard import FOLLOW_RESOURCES

# The module the builder's epilogue imports in every adapter, as a path below the package.
_GUARD_MODULE = tuple(wrapper_guard.__name__.split(".")[1:])


def _slave_stub(package: str, adapter_module: str, class_name: str) -> str:
    """The slave module pythonfmu's wrapper names: FOLLOW_RESOURCES, the slave class from the adapter's
    module, the guard. The wrapper compiles and runs this source a second time at every instantiation
    (wrapper_guard, 1), so it is these few lines, not the adapter."""
    return (f"# Written by flexlambda's FMU builder; see {package}/cosim/pythonfmu_compat/wrapper_guard.py for why."
            + FOLLOW_RESOURCES.format(package=package)
            + f"from {adapter_module} import {class_name}  # noqa: F401\n"
            f"from {'.'.join((package, *_GUARD_MODULE))} import balance_module_dict as _flexlambda_balance\n"
            f"_flexlambda_balance(globals(), locals(), {adapter_module!r})\n")


def _slave_class(module_name: str):
    """The slave class the way pythonfmu picks it: the Fmi2Slave subclass with the longest MRO."""
    from pythonfmu import Fmi2Slave

    module = importlib.import_module(module_name)
    candidates = [obj for _, obj in inspect.getmembers(module, inspect.isclass)
                  if issubclass(obj, Fmi2Slave) and not inspect.isabstract(obj)]
    if not candidates:
        raise UserError(f"{module.__file__}: no concrete Fmi2Slave subclass")
    longest = max(len(c.__mro__) for c in candidates)
    chosen = [c for c in candidates if len(c.__mro__) == longest]
    if len(chosen) > 1:
        raise UserError(f"{module.__file__}: more than one slave class: {', '.join(c.__name__ for c in chosen)}")
    return chosen[0]


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[-1] if text else ''}".rstrip(": ")


_EXTENSION_SUFFIXES = (".so", ".pyd", ".dylib")


def _only_runnable_binaries(entries: dict[str, bytes]) -> dict[str, bytes]:
    """Drop pythonfmu's binaries for platforms the bundled resources cannot run on.

    pythonfmu ships its wrapper for every platform it has one for, but compiled
    modules in the resources (the package's kernels) run only on the platform
    they were built on: an FMU that offered win64 there would fail at
    instantiation with a misleading message. So when the resources hold any,
    only the build platform's binaries stay, and that is all the FMU declares.
    """
    from fmpy import platform

    compiled = any(name.startswith("resources/") and name.endswith(_EXTENSION_SUFFIXES) for name in entries)
    if not compiled:
        return entries
    return {name: data for name, data in entries.items()
            if not name.startswith("binaries/") or name.split("/")[1] == platform}


def declared_identifier(model_description: bytes) -> str:
    """The co-simulation modelIdentifier: the binary's file name."""
    from lxml import etree

    return etree.fromstring(model_description).find("CoSimulation").get("modelIdentifier")


_BUILDER_IMPORT = b"from .builder import FmuBuilder\n"
_LAZY_BUILDER = b'''

def __getattr__(name):  # added by flexlambda's FMU builder: an FMU runs without the builder and its imports
    if name == "FmuBuilder":
        from .builder import FmuBuilder
        return FmuBuilder
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
'''


def _without_builder_import(entries: dict[str, bytes]) -> dict[str, bytes]:
    """The pythonfmu copy in the resources imports its builder (logging, xml.dom) only if asked for it."""
    name = "resources/pythonfmu/__init__.py"
    source = entries.get(name, b"")
    if _BUILDER_IMPORT not in source:
        return entries
    return {**entries, name: source.replace(_BUILDER_IMPORT, b"") + _LAZY_BUILDER}


def _rewrite_archive(built: Path, target: Path, declared: Declarations, stage: Path) -> None:
    """Copy pythonfmu's archive to ``target`` with our modelDescription and byte-compiled resources."""
    try:
        with zipfile.ZipFile(built) as zin:
            entries = {info.filename: zin.read(info) for info in zin.infolist() if not info.is_dir()}
    except zipfile.BadZipFile as exc:
        raise UserError(f"{built}: pythonfmu wrote a broken archive: {exc}") from None
    entries["modelDescription.xml"] = complete_model_description(entries["modelDescription.xml"], declared)
    entries = _only_runnable_binaries(entries)
    entries = with_launcher(entries, declared_identifier(entries["modelDescription.xml"]))
    entries = _without_builder_import(entries)
    # Byte-compile what pythonfmu put under resources/, from the archive's own copies.
    resources = stage / "compiled" / "resources"
    for name, data in entries.items():
        if name.startswith("resources/") and name.endswith(".py"):
            path = stage / "compiled" / name
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_bytes(data)
    compiled = {}
    for pyc in compile_package(resources):
        compiled[pyc.relative_to(stage / "compiled").as_posix()] = pyc.read_bytes()
    target.parent.mkdir(parents=True, exist_ok=True)
    partial = target.with_suffix(".fmu.partial")
    with zipfile.ZipFile(partial, "w", compression=zipfile.ZIP_DEFLATED) as zout:
        for name in sorted({**entries, **compiled}):
            zout.writestr(name, entries[name] if name in entries else compiled[name])
    partial.replace(target)


def build_fmu(source_py: str | Path, out_dir: str | Path, *,
              project_files: Iterable[str | Path] = (), documentation: str | Path | None = None,
              package_dir: str | Path | None = None, bundle_with: Iterable[str | Path] = ()) -> Path:
    """Build the FMU of the slave class in ``source_py`` into ``out_dir``; return its path.

    The slave declares its units, output dependencies and capabilities as
    class attributes (see ``flexlambda.cosim.fmu.slave.StatefulSlave``).
    ``project_files`` are copied into the resources next to the adapter;
    ``package_dir`` bundles another copy of the package than this one (tests
    use it to build FMUs of two versions). The FMU bundles what its adapter
    imports, and what the adapters ``bundle_with`` import: FMUs built with the
    same set then bundle the same files, under one private name, so in one
    process they share one import of it (and its caches: the robot's modal
    reduction is computed once for the plant and the controller). Every
    failure is a one-line ``UserError``.
    """
    from pythonfmu.builder import FmuBuilder

    source = Path(source_py).resolve()
    if not source.is_file() or source.suffix != ".py":
        raise UserError(f"{source_py}: no such Python source")
    if not FmuBuilder.has_binary():
        raise UserError("pythonfmu has no FMU binary for this platform")

    root = Path(package_dir).resolve() if package_dir is not None else package_root()
    original = source.read_text(encoding="utf-8")
    # Only what the adapters (and the guard below) import, named after exactly those files.
    entries = [_GUARD_MODULE, *adapter_entries(original, str(source))]
    for other in map(Path, bundle_with):
        try:
            entries += adapter_entries(other.read_text(encoding="utf-8"), str(other))
        except OSError as exc:
            raise UserError(f"{other}: cannot read the adapter: {exc.strerror or exc}") from None
    files = bundled_files(root, entries)
    package = private_name(root, files)
    adapter = rewrite_imports(original, package, str(source))
    # Its own module name, too: the C wrapper imports the slave module by name, so two
    # FMUs whose adapters share a file name would otherwise share one module.
    module_name = f"{source.stem}_{hashlib.sha256((package + adapter).encode()).hexdigest()[:8]}"
    # The adapter is a module of its own; the slave module the wrapper names only imports its class.
    adapter_module = f"{module_name}_adapter"

    with tempfile.TemporaryDirectory(prefix="flexlambda_fmu_") as tmp:
        stage = Path(tmp)
        (stage / "src").mkdir()
        copy_package(root, stage / "src", package, files)
        adapter_file = stage / "src" / f"{adapter_module}.py"
        adapter_file.write_text(adapter, encoding="utf-8")
        script = stage / "src" / f"{module_name}.py"

        modules_before = set(sys.modules)
        path_before = list(sys.path)
        sys.path.insert(0, str(stage / "src"))
        try:
            slave_class = _slave_class(adapter_module)
            script.write_text(_slave_stub(package, adapter_module, slave_class.__name__), encoding="utf-8")
            declared = Declarations.of(slave_class)
            built = FmuBuilder.build_FMU(script, dest=stage / "out",
                                         project_files=[stage / "src" / package, adapter_file,
                                                        *map(Path, project_files)],
                                         documentation_folder=documentation)
        except UserError:
            raise
        except Exception as exc:
            raise UserError(f"{source}: pythonfmu could not build the FMU: {_one_line(exc)}") from None
        finally:
            # Leave this interpreter as it was: the staged modules are gone with the temp dir.
            sys.path[:] = path_before
            for name in set(sys.modules) - modules_before:
                if name in (module_name, adapter_module) or name == package or name.startswith(package + "."):
                    del sys.modules[name]

        target = Path(out_dir) / Path(built).name
        try:
            _rewrite_archive(Path(built), target, declared, stage)
        except OSError as exc:
            raise UserError(f"{target}: cannot write the FMU: {exc.strerror or exc}") from None

    from fmpy.validation import validate_fmu

    problems = validate_fmu(str(target))
    if problems:
        raise UserError(f"{target}: not a valid FMU: {problems[0]}"
                        + (f" (and {len(problems) - 1} more problems)" if len(problems) > 1 else ""))
    return target
