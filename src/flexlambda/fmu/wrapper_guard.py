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

Neither is about the GIL, ``Py_Finalize`` or ``dlclose``: in a Python host
the wrapper never initializes or finalizes the interpreter (it sees
``Py_IsInitialized()``) and holds no Python object across a dlclose once the
instance is freed. The fix belongs in the wrapper; until then, our FMUs work
around both from the Python side:

1. the builder ends every adapter module with a call to
   :func:`balance_module_dict`, which returns the reference exactly when the
   module source runs inside ``findClass`` (the only run whose locals are not
   its globals), so each instantiation is balanced;
2. ``flexlambda.fmu.slave.StatefulSlave`` lets no exception out of an FMI
   entry point (it logs the error and reports fmi2Discard from ``do_step``).

A host that loads third-party pythonfmu FMUs can avoid bug 2 by not calling
fmi2FreeInstance on an instance that returned fmi2Error or fmi2Fatal.
"""
from __future__ import annotations

import ctypes

# The pythonfmu versions whose C wrapper has the borrowed-reference release.
AFFECTED_VERSIONS = frozenset({"0.7.0"})

_incref = ctypes.pythonapi.Py_IncRef
_incref.argtypes = [ctypes.py_object]
_incref.restype = None


def balance_module_dict(module_globals: dict, module_locals: dict) -> bool:
    """Give the module's dict the reference ``findClass`` is about to release.

    Call it at the end of the module as ``balance_module_dict(globals(),
    locals())``. A normal import runs the module with locals == globals and
    nothing happens; ``findClass``'s second run has separate locals.
    """
    if module_locals is module_globals:
        return False
    _incref(module_globals)
    return True
