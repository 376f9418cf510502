"""Ctrl-C between steps, never inside an FMU.

Python runs a signal handler in whatever bytecode executes next. During a
co-simulation of Python FMUs that is mostly the FMUs' own code, called from
pythonfmu's C wrapper, and a KeyboardInterrupt raised there makes the wrapper
release the instance's objects twice (flexlambda/cosim/pythonfmu_compat/wrapper_guard.py, point
2): the heap is corrupted and the process aborts later. So while the step
loop runs, SIGINT only raises a flag; the loop checks it between steps (the
compiled loop between chunks) and raises KeyboardInterrupt there, in the
master, which then frees every FMU as after any other failure.
"""
from __future__ import annotations

import contextlib
import signal
import threading


class DeferredInterrupt:
    def __init__(self):
        self.requested = False

    def check(self) -> None:
        """Raise the KeyboardInterrupt that arrived since the loop started, if one did."""
        if self.requested:
            raise KeyboardInterrupt


@contextlib.contextmanager
def deferred_interrupt():
    """SIGINT becomes a flag for the duration (only in the main thread, where handlers can be set)."""
    deferred = DeferredInterrupt()
    if threading.current_thread() is not threading.main_thread() or \
            signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
        yield deferred  # somebody else handles SIGINT (or cannot here): leave it to them
        return

    def note(signum, frame):
        deferred.requested = True

    previous = signal.signal(signal.SIGINT, note)
    try:
        yield deferred
    finally:
        signal.signal(signal.SIGINT, previous)
