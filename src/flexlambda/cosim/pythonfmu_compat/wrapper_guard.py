"""Balance a reference that pythonfmu 0.7.0's C wrapper takes away from the slave module.

Why a Python process hosting pythonfmu FMUs aborts now and then
(``corrupted double-linked list``, ``free(): invalid pointer``, a segfault),
often only at exit, read from PythonFMU 0.7.0's ``PySlaveInstance.cpp``:

1. ``findClass`` (run by every fmi2Instantiate) imports the slave module,
   executes its source a second time with the module's ``__dict__`` as
   globals and a fresh dict as locals, and then ``Py_DECREF``s that
   ``__dict__``, which ``PyModule_GetDict`` lent it (a borrowed reference).
   Every instantiation therefore takes one reference from the module's dict.
   It goes unnoticed only while the class objects the second execution leaks
   (their MRO lists are never released) keep enough references through their
   methods' ``__globals__``; a thin adapter whose class defines few or no
   methods of its own drops the dict to zero while the module still uses it:
   the memory is reused and the later releases corrupt the heap.
2. ``handle_py_exception`` (any Python exception in any FMI call) releases
   the instance, its class and its log queue without clearing the pointers,
   and ``fmi2FreeInstance`` releases them again. That double ``Py_DECREF``
   frees objects that are still in use; glibc notices when it consolidates
   the heap, which is often at interpreter shutdown.

3. ``findClass`` gets the slave module with ``PyImport_ImportModule``, i.e.
   from ``sys.modules`` when it was imported before. A second copy of the same
   FMU in one process (a second co-simulation: a new extraction, the first one
   deleted) then re-executes the new source in the first copy's namespace,
   whose ``__file__`` names a folder that is gone, and finds the bundled
   package with a ``__path__`` into that folder. Module-level code that reads a
   shipped file raises inside ``findClass``, which the wrapper does not handle:
   the host segfaults in fmi2Instantiate.

4. The binary keeps a static ``std::shared_ptr<PyState> pyState`` (the
   interpreter guard ``createInstance`` makes) and an ``__attribute__((destructor))``
   that clears it (``finalizePythonInterpreter``: ``pyState = nullptr``). That
   is right at a dlclose that unloads the library, but the first copy of the
   binary loaded in a process is never unloaded: it defines ``STB_GNU_UNIQUE``
   symbols (libstdc++'s ``make_shared`` tag and ``<regex>`` statics), which glibc
   makes process-wide and the library undeletable, so every later dlclose of it
   is a no-op. At exit, ``exit()`` first runs the C++ static destructors, and
   ``pyState``'s frees the guard's 128-byte block; then ``_dl_fini`` runs the
   destructor hook, whose ``pyState = nullptr`` releases the already destroyed
   shared_ptr once more and decrements its use count, the int at offset 8 of the
   freed block. When that block has gone to glibc's unsorted bin, offset 8 is
   the bin's ``bk`` link: the next consolidation (libgfortran's ``close_units``
   at exit) finds ``fd->bk != p`` and aborts with ``corrupted double-linked
   list``, after every result was written. Whether the block lands there is a
   matter of the heap's layout (tcache full or not, its neighbours free or not),
   hence the rare aborts; with ``GLIBC_TUNABLES=glibc.malloc.tcache_count=0:
   glibc.malloc.mxfast=0`` the robot run aborts every time, and valgrind
   reports the invalid read in ``finalizePythonInterpreter`` of a block freed
   by ``__run_exit_handlers`` and allocated in ``createInstance``.

Only 4 involves ``dlclose`` and static destruction, and none involves the GIL or
``Py_Finalize``: in a Python host the wrapper never initializes or finalizes
the interpreter (it sees ``Py_IsInitialized()``), its guard owns nothing, and
the wrapper holds no Python object across a dlclose once the instance is freed.
The fixes belong in the wrapper; until then, our FMUs work around 1-3 from the
Python side and our master avoids 4:

1. the builder makes the slave module a stub of a few lines that imports the
   slave class from the adapter, a module of its own (so what ``findClass``
   compiles and runs again is the stub, not the adapter), and ends it with a
   call to :func:`balance_module_dict`, which returns the reference exactly when the
   module source runs inside ``findClass`` (the only run whose locals are not
   its globals), so each instantiation is balanced;
2. ``flexlambda.cosim.fmu.slave.StatefulSlave`` lets no exception out of an FMI
   entry point (it logs the error and reports fmi2Discard from ``do_step``);
3. the builder puts :data:`FOLLOW_RESOURCES` first in the slave module, before
   the adapter and the bundled package are imported, which points the bundled
   package at the copy being instantiated, and :func:`balance_module_dict` drops
   the slave module and its adapter from ``sys.modules`` once the wrapper holds
   the class, so the next instantiation imports them afresh;
4. ``flexlambda.cosim.master.fmu_component.LocalFMU.free`` calls the binary's exported
   ``finalizePythonInterpreter`` between fmi2FreeInstance and the dlclose, while
   the static is alive: the shared_ptr is empty at exit and both exit-time
   releases do nothing. Being the host's step, it covers third-party pythonfmu
   FMUs too. For other Python hosts (fmpy used directly, libcosimpy), a hosted
   ``StatefulSlave`` calls :func:`release_at_exit`: when the interpreter exits,
   before the C++ static destructors, the binary still loaded (if any) is
   reset the same way. Only in a process that is a Python interpreter: there
   the guard owns nothing, while in a program that embeds Python through the
   wrapper the guard owns the interpreter, whose finalization would then run
   this very hook.

Our FMUs' launcher (``launcher.py``, the binary in front of the wrapper on
Linux) also empties the guard after the last fmi2FreeInstance of its binary,
in any host, Python or not.

A host that loads third-party pythonfmu FMUs can avoid bug 2 by not calling
fmi2FreeInstance on an instance that returned fmi2Error or fmi2Fatal, and bug 4
by calling ``finalizePythonInterpreter`` before it unloads the binary.
"""
from __future__ import annotations

import atexit
import ctypes
import os
import sys
from pathlib import Path

from . import needs_workarounds

_incref = ctypes.pythonapi.Py_IncRef
_incref.argtypes = [ctypes.py_object]
_incref.restype = None


# Source the builder puts first in the slave module, before the adapter and the bundled package are imported
# (format with package=...). pythonfmu finds modules through sys.modules, so a
# second copy of an FMU (a new extraction, the first one deleted) can find the
# bundled package already imported from a folder that is gone, and a submodule
# not imported yet would then fail to load. The copies are identical (the
# package name is a hash of its content), so every loaded package of that name
# is pointed at this copy first. Plain code, because nothing of the package
# may be imported before it has run.
FOLLOW_RESOURCES = """
import os as _flexlambda_os, sys as _flexlambda_sys
_flexlambda_root = _flexlambda_os.path.join(_flexlambda_os.path.dirname(_flexlambda_os.path.abspath(__file__)),
                                            "{package}")
for _flexlambda_name, _flexlambda_module in list(_flexlambda_sys.modules.items()):
    if _flexlambda_name.split(".")[0] == "{package}" and hasattr(_flexlambda_module, "__path__"):
        _flexlambda_path = _flexlambda_os.path.join(_flexlambda_root, *_flexlambda_name.split(".")[1:])
        if _flexlambda_path not in _flexlambda_module.__path__:
            _flexlambda_module.__path__.insert(0, _flexlambda_path)
"""


def balance_module_dict(module_globals: dict, module_locals: dict, *adapter_modules: str) -> bool:
    """Give the module's dict the reference ``findClass`` is about to release.

    Call it at the end of the slave module as ``balance_module_dict(globals(),
    locals(), ADAPTER)``, ADAPTER the module its slave class comes from. A
    normal import runs the module with locals == globals and nothing happens;
    ``findClass``'s second run has separate locals.
    """
    if module_locals is module_globals:
        return False
    if needs_workarounds():
        _incref(module_globals)
    # The wrapper finds the module through sys.modules, so a later fmi2Instantiate
    # of another copy of this FMU (a new extraction, the old one deleted) would
    # re-execute the new source in this module's namespace, with this module's
    # __file__: module-level code would read files that are gone, and the
    # wrapper mishandles the exception (a segfault). Dropping the module here,
    # once the wrapper holds its own reference, makes the next instantiation
    # import it afresh from the resources folder the wrapper has just put first
    # on sys.path; instances alive keep their class and module.
    for name in (module_globals.get("__name__", ""), *adapter_modules):
        sys.modules.pop(name, None)
    # findClass then builds a C++ regex for every class in the MRO of every class the run left in its
    # locals (the imported ones too), about 0.1 ms each: only the classes that can be its pick stay,
    # those that have an Fmi2Slave below them, so what it picks is unchanged.
    for name, value in list(module_locals.items()):
        if not (isinstance(value, type) and any(base.__name__ == "Fmi2Slave" for base in value.__mro__[1:])):
            del module_locals[name]
    return True


# pythonfmu's export that empties the static guard (point 4).
RESET_SYMBOL = "finalizePythonInterpreter"
_binaries_to_reset: set[str] = set()
_resources_seen: set[str] = set()  # folders registered: every instance of a copy calls, look once


def _python_host() -> bool:
    """Whether this process is a Python interpreter, not a program embedding one."""
    try:
        return os.path.realpath("/proc/self/exe") == os.path.realpath(sys.executable)
    except (OSError, TypeError):
        return False


def release_at_exit(resources: str | None) -> bool:
    """Reset the guard of this FMU's binary when the interpreter exits (point 4), in a Python host on Linux.

    ``resources`` is the FMU's resources folder, as the wrapper passes it; its
    binary lies beside it. Returns whether the reset was registered.
    """
    if not resources or not sys.platform.startswith("linux") or not _python_host():
        return False
    if resources in _resources_seen:
        return True
    binaries = {name for path in Path(resources).parent.glob("binaries/linux*/*.so") for name in _spellings(str(path))}
    if not binaries:
        return False
    if not _binaries_to_reset:
        atexit.register(_reset_loaded_binaries)
    _binaries_to_reset.update(binaries)
    _resources_seen.add(resources)
    return True


def _spellings(path: str) -> set[str]:
    """The names a host may have loaded the binary at ``path`` by.

    Some hosts (Ecos, fmu-manipulation-toolbox's container) pass the resources
    as ``file:////tmp/...``, so the slave hears ``//tmp/...``, while the binary
    was loaded as ``/tmp/...``; glibc matches a loaded library by the name it
    was loaded by, so both spellings are kept.
    """
    return {path, "/" + path.lstrip("/")} if path.startswith("//") else {path}


def _reset_loaded_binaries() -> int:
    """At exit: the reset in each registered binary that is still loaded (by the name it was loaded by,
    which glibc matches even when the file is gone). How many were reset."""
    count = 0
    handles = set()
    for path in sorted(_binaries_to_reset):
        try:
            dll = ctypes.CDLL(path, mode=os.RTLD_NOLOAD)  # only a copy that is still loaded
        except OSError:
            continue  # unloaded at its dlclose, which ran the reset itself (or not loaded by this name)
        if dll._handle not in handles:  # two spellings of one binary
            handles.add(dll._handle)
            count += reset_guard(dll)
    return count


def reset_guard(dll: ctypes.CDLL) -> bool:
    """Empty a loaded pythonfmu binary's static interpreter guard (point 4); False if it has none."""
    reset = getattr(dll, RESET_SYMBOL, None)
    if reset is None:  # not a pythonfmu binary (or one without the guard)
        return False
    reset.argtypes, reset.restype = [], None
    reset()
    return True
