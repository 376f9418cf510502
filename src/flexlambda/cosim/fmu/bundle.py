"""Bundle the flexlambda package into an FMU under a private, content-derived name.

All Python FMUs in one process share one interpreter and one ``sys.modules``.
Two FMUs that both shipped ``flexlambda`` would get whichever was imported
first. So each FMU ships the package as ``_flexlambda_<hash of its files>``:
FMUs built from the same sources share one import, FMUs built from different
ones never see each other's code. This works because every import inside the
package is relative; the adapter's absolute ``flexlambda`` imports are
rewritten to the private name.
"""
from __future__ import annotations

import ast
import hashlib
import importlib.util
import py_compile
import re
import shutil
from pathlib import Path

from ..errors import UserError

PACKAGE = "flexlambda"
_SKIPPED_DIRS = {"__pycache__"}
_SKIPPED_SUFFIXES = {".pyc", ".pyo"}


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


def content_hash(root: Path) -> str:
    digest = hashlib.sha256()
    for relative in package_files(root):
        digest.update(relative.as_posix().encode() + b"\0")
        digest.update((root / relative).read_bytes())
        digest.update(b"\0")
    return digest.hexdigest()


def private_name(root: Path) -> str:
    return f"_{PACKAGE}_{content_hash(root)[:8]}"


def _absolute_self_imports(path: Path, source: str) -> list[str]:
    try:
        tree = ast.parse(source, filename=str(path))
    except SyntaxError as exc:
        raise UserError(f"{path}:{exc.lineno}: syntax error: {exc.msg}") from None
    found = []
    for node in ast.walk(tree):
        names = []
        if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [node.module]
        elif isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        found += [f"line {node.lineno}" for name in names if name.split(".")[0] == PACKAGE]
    return found


def copy_package(root: Path, dest: Path, name: str) -> Path:
    """Copy the package at ``root`` to ``dest/name``; refuse absolute self-imports."""
    target = dest / name
    for relative in package_files(root):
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
