"""Bundle the flexlambda modules an FMU imports under a private, content-derived name.

All Python FMUs in one process share one interpreter and one ``sys.modules``.
Two FMUs that both shipped ``flexlambda`` would get whichever was imported
first. So each FMU ships the package as ``_flexlambda_<hash of its files>``:
FMUs that bundle the same files share one import, FMUs that bundle different
ones never see each other's code. This works because every import inside the
package is relative; the adapter's absolute ``flexlambda`` imports are
rewritten to the private name.

An FMU carries only what its adapter imports (:func:`bundled_files`): the
modules reached from the adapter's ``flexlambda`` imports, following every
import of the package in them (at any depth of the code, so a rare path's
import is there when that path runs), the ``__init__`` of every package on
the way, and the data those modules read at run time: a compiled library
(``*.so``) that a module of its folder names, any other non-source file of
their folders. Fewer files make a smaller archive, a faster unzip and a
load that never sees the command line, the study or the build tooling.
"""
from __future__ import annotations

import ast
import hashlib
import importlib.util
import py_compile
import re
import shutil
from pathlib import Path
from typing import Iterable

from ..errors import UserError

PACKAGE = "flexlambda"
_SKIPPED_DIRS = {"__pycache__"}
_SKIPPED_SUFFIXES = {".pyc", ".pyo"}
# Build inputs, not needed to run: the C kernels' sources travel in the sdist, not in FMUs.
_SOURCE_SUFFIXES = {".py", ".c", ".h"}
_LIBRARY_SUFFIXES = {".so", ".pyd", ".dll", ".dylib"}


def package_root() -> Path:
    """The directory of the package this module belongs to (whatever it is called)."""
    return Path(__file__).resolve().parents[2]


def package_files(root: Path) -> list[Path]:
    """Every file the package needs at run time, relative to ``root``, in a stable order."""
    files = []
    for path in sorted(root.rglob("*")):
        relative = path.relative_to(root)
        if path.is_file() and not _SKIPPED_DIRS.intersection(relative.parts[:-1]) \
                and path.suffix not in _SKIPPED_SUFFIXES:
            files.append(relative)
    return files


def content_hash(root: Path, files: Iterable[Path] | None = None) -> str:
    """Hash of ``files`` (relative to ``root``; default: the whole package), names and bytes."""
    digest = hashlib.sha256()
    for relative in sorted(files) if files is not None else package_files(root):
        digest.update(relative.as_posix().encode() + b"\0")
        digest.update((root / relative).read_bytes())
        digest.update(b"\0")
    return digest.hexdigest()


def private_name(root: Path, files: Iterable[Path] | None = None) -> str:
    """The name the bundled ``files`` (default: the whole package) are imported by."""
    return f"_{PACKAGE}_{content_hash(root, files)[:8]}"


def _parse(path: Path, source: str) -> ast.Module:
    try:
        return ast.parse(source, filename=str(path))
    except SyntaxError as exc:
        raise UserError(f"{path}:{exc.lineno}: syntax error: {exc.msg}") from None


def _imported(tree: ast.Module, package: tuple[str, ...] | None) -> list[tuple[str, ...]]:
    """Modules of the package an AST may import, as paths below the package: every
    ``from``/``import`` anywhere in it, relative ones resolved against ``package``
    (the importing module's own package; None for a module outside it, an adapter),
    absolute ones of ``flexlambda``. A name
    imported from a module may be a submodule: it is listed too, and dropped later
    when no file has it."""
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            module = tuple(node.module.split(".")) if node.module else ()
            if node.level:
                if package is None or node.level - 1 > len(package):
                    continue  # outside the package or beyond its top: nothing of ours to bundle
                target = package[:len(package) - (node.level - 1)] + module
            elif module[:1] == (PACKAGE,):
                target = module[1:]
            else:
                continue
            found.append(target)
            found += [target + (alias.name,) for alias in node.names if alias.name != "*"]
        elif isinstance(node, ast.Import):
            found += [tuple(alias.name.split(".")[1:]) for alias in node.names
                      if alias.name.split(".")[0] == PACKAGE]
    return found


def _module_file(root: Path, module: tuple[str, ...]) -> Path | None:
    """The file of ``module`` (a path below the package) relative to ``root``, None if there is none."""
    base = root.joinpath(*module)
    if (base / "__init__.py").is_file():
        return (base / "__init__.py").relative_to(root)
    if module and base.with_suffix(".py").is_file():
        return base.with_suffix(".py").relative_to(root)
    if module and base.parent.is_dir():  # an extension module: NAME.so, NAME.<abi tag>.so, ...
        for path in sorted(base.parent.iterdir()):
            if path.name.split(".")[0] == base.name and path.suffix in _LIBRARY_SUFFIXES and path.is_file():
                return path.relative_to(root)
    return None


def _data_files(root: Path, folder: Path, sources: str) -> list[Path]:
    """What the modules of ``folder`` (their concatenated ``sources``) may read at run time:
    a compiled library whose name (up to its first dot) they mention, any other file that
    is not a source, and the same in its sub-folders that are not packages."""
    found = []
    for path in sorted((root / folder).iterdir()):
        if path.is_dir():
            if path.name not in _SKIPPED_DIRS and not (path / "__init__.py").exists():
                found += _data_files(root, path.relative_to(root), sources)
        elif path.suffix in _LIBRARY_SUFFIXES:
            if path.name.split(".")[0] in sources:
                found.append(path.relative_to(root))
        elif path.suffix not in _SOURCE_SUFFIXES | _SKIPPED_SUFFIXES:
            found.append(path.relative_to(root))
    return found


def bundled_files(root: Path, entries: Iterable[tuple[str, ...]]) -> list[Path]:
    """The files an FMU needs of the package at ``root`` to import ``entries`` (paths below
    the package, e.g. ``("robot", "model", "plant")``), relative to ``root``, sorted."""
    modules: dict[Path, str] = {}  # file -> its source ("" for an extension module)
    pending = [()] + [tuple(entry) for entry in entries]
    while pending:
        module = pending.pop()
        # The packages on the way first: importing a.b.c runs a/__init__ and a/b/__init__.
        for depth in range(len(module) + 1):
            relative = _module_file(root, module[:depth])
            if relative is None or relative in modules:
                continue
            if relative.suffix != ".py":
                modules[relative] = ""
                continue
            path = root / relative
            source = path.read_text(encoding="utf-8")
            modules[relative] = source
            # A module's own package: its folder (for an __init__, the package itself).
            pending += _imported(_parse(path, source), relative.parent.parts)
    files = set(modules)
    by_folder: dict[Path, list[str]] = {}
    for relative, source in modules.items():
        by_folder.setdefault(relative.parent, []).append(source)
    for folder, sources in by_folder.items():
        files.update(_data_files(root, folder, "\n".join(sources)))
    return sorted(files)


def adapter_entries(source: str, filename: str = "<adapter>") -> list[tuple[str, ...]]:
    """The modules of the package an adapter imports (paths below the package)."""
    return [module for module in _imported(_parse(Path(filename), source), None) if module]


def _absolute_self_imports(path: Path, source: str) -> list[str]:
    tree = _parse(path, source)
    found = []
    for node in ast.walk(tree):
        names = []
        if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [node.module]
        elif isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        found += [f"line {node.lineno}" for name in names if name.split(".")[0] == PACKAGE]
    return found


def copy_package(root: Path, dest: Path, name: str, files: Iterable[Path] | None = None) -> Path:
    """Copy ``files`` of the package at ``root`` (default: all) to ``dest/name``; refuse absolute self-imports."""
    target = dest / name
    for relative in files if files is not None else package_files(root):
        source = root / relative
        if source.suffix == ".py":
            found = _absolute_self_imports(source, source.read_text(encoding="utf-8"))
            if found:
                raise UserError(f"{source}: absolute import of {PACKAGE} ({', '.join(found)}); "
                                f"imports inside the package must be relative to be bundled")
        (target / relative).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(source, target / relative)
    return target


def compile_package(target: Path) -> list[Path]:
    """Byte-compile every module to an unchecked-hash .pyc next to it.

    An FMU is unzipped afresh for every load and zip extraction does not keep
    modification times, so timestamp-checked caches would be stale every time;
    unchecked-hash ones are used as they are, and nothing is recompiled at load.
    """
    written = []
    for source in sorted(target.rglob("*.py")):
        cfile = Path(importlib.util.cache_from_source(str(source)))
        py_compile.compile(str(source), cfile=str(cfile), dfile=source.relative_to(target.parent).as_posix(),
                           doraise=True, invalidation_mode=py_compile.PycInvalidationMode.UNCHECKED_HASH)
        written.append(cfile)
    return written


_FROM = re.compile(rf"\bfrom(\s+){PACKAGE}\b")
_IMPORT_AS = re.compile(rf"(?<![\w.]){PACKAGE}((?:\.\w+)*\s+as\s)")


def rewrite_imports(source: str, name: str, filename: str = "<adapter>") -> str:
    """Point the adapter's ``flexlambda`` imports at the bundled copy ``name``."""
    try:
        tree = ast.parse(source, filename=filename)
    except SyntaxError as exc:
        raise UserError(f"{filename}:{exc.lineno}: syntax error: {exc.msg}") from None
    lines = source.splitlines(keepends=True)
    # Edit from the end so earlier offsets stay valid.
    nodes = [node for node in ast.walk(tree) if isinstance(node, (ast.Import, ast.ImportFrom))]
    for node in sorted(nodes, key=lambda n: (n.lineno, n.col_offset), reverse=True):
        if isinstance(node, ast.ImportFrom):
            if node.level or not node.module or node.module.split(".")[0] != PACKAGE:
                continue
            pattern, replacement = _FROM, rf"from\1{name}"
        else:
            ours = [alias for alias in node.names if alias.name.split(".")[0] == PACKAGE]
            if not ours:
                continue
            bare = [alias.name for alias in ours if alias.asname is None]
            if bare:
                raise UserError(f"{filename}:{node.lineno}: write 'import {bare[0]} as NAME' or "
                                f"'from {bare[0]} import ...': a bare import binds the name "
                                f"'{PACKAGE}', which the bundled copy does not have")
            pattern, replacement = _IMPORT_AS, rf"{name}\1"
        first, last = node.lineno - 1, node.end_lineno - 1
        segment = "".join(lines[first:last + 1])
        start = node.col_offset
        end = len(segment) - (len(lines[last]) - node.end_col_offset)
        edited = segment[:start] + pattern.sub(replacement, segment[start:end]) + segment[end:]
        lines[first:last + 1] = [edited]
    rewritten = "".join(lines)
    left = _absolute_self_imports(Path(filename), rewritten)
    if left:
        raise UserError(f"{filename}: could not rewrite the {PACKAGE} imports at {', '.join(left)}")
    return rewritten
