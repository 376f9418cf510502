"""Stop requests (Ctrl-C, SIGTERM, SIGHUP) between steps, never inside an FMU.

Python runs a signal handler in whatever bytecode executes next. During a
co-simulation of Python FMUs that is mostly the FMUs' own code, called from
pythonfmu's C wrapper, and a KeyboardInterrupt raised there makes the wrapper
release the instance's objects twice (cosim/pythonfmu_compat/wrapper_guard.py,
point 2): the heap is corrupted and the process aborts later. So while the
step loop runs, SIGINT, SIGTERM (what ``timeout``, a job scheduler or systemd
send) and SIGHUP (a closed terminal) only raise a flag; the loop checks it
between steps (the compiled loop between chunks) and raises ``StopRequested``
there, in the master, which then ends the run as after any other failure.

A step that never returns (an FMU hanging in doStep) never reaches that
check. For it, the request starts a watchdog: when the loop has not taken the
request within ``grace`` seconds, the watchdog thread calls ``on_hang`` (the
run's last words: rows on disk, safe state, one line) and ends the process
with the request's exit status. A second request of the same kind during the
grace period escalates at once.
"""
from __future__ import annotations

import contextlib
import os
import signal
import threading
from typing import Callable

SIGNALS = tuple(s for s in (signal.SIGINT, getattr(signal, "SIGTERM", None), getattr(signal, "SIGHUP", None))
                if s is not None)
DEFAULT_GRACE = 3.0


class StopRequested(KeyboardInterrupt):
    """A stop request taken between steps; a KeyboardInterrupt, so what ignores Ctrl-C ignores it too."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum

    @property
    def what(self) -> str:
        """How the request reads in the one-line message: ``Ctrl-C`` or the signal's name."""
        return "Ctrl-C" if self.signum == signal.SIGINT else signal.Signals(self.signum).name

    @property
    def exit_status(self) -> int:
        """The shell's convention for a process ended by a signal: 128 + its number."""
        return 128 + self.signum


class DeferredInterrupt:
    def __init__(self, grace: float = DEFAULT_GRACE, on_hang: Callable[[StopRequested], None] | None = None):
        self.requested: int | None = None  # the signal number of the first request
        self._grace = grace
        self._on_hang = on_hang
        self._taken = threading.Event()
        self._timer: threading.Timer | None = None
        self._lock = threading.Lock()

    def note(self, signum: int) -> None:
        """A request arrived (called from the signal handler, in the main thread)."""
        with self._lock:
            first = self.requested is None
            if first:
                self.requested = signum
        if first:
            if self._on_hang is not None:
                self._timer = threading.Timer(self._grace, self._escalate)
                self._timer.daemon = True
                self._timer.start()
        elif self._on_hang is not None and not self._taken.is_set():
            # asked twice: the user does not want to wait for the watchdog
            threading.Thread(target=self._escalate, daemon=True).start()

    def check(self) -> None:
        """Raise the StopRequested that arrived since the loop started, if one did."""
        if self.requested is not None:
            self._taken.set()
            if self._timer is not None:
                self._timer.cancel()
            raise StopRequested(self.requested)

    def close(self) -> None:
        self._taken.set()
        if self._timer is not None:
            self._timer.cancel()

    def _escalate(self) -> None:
        """The loop did not take the request: it is stuck inside a component."""
        if self._taken.is_set():
            return
        self._taken.set()
        request = StopRequested(self.requested if self.requested is not None else signal.SIGINT)
        try:
            if self._on_hang is not None:
                self._on_hang(request)
        finally:
            os._exit(request.exit_status)


@contextlib.contextmanager
def deferred_interrupt(grace: float = DEFAULT_GRACE, on_hang: Callable[[StopRequested], None] | None = None):
    """The stop signals become a flag for the duration (only in the main thread, where handlers can be set).

    A signal whose handler somebody else has set (not Python's default) is
    left to them.
    """
    deferred = DeferredInterrupt(grace, on_hang)
    if threading.current_thread() is not threading.main_thread():
        yield deferred
        return
    defaults = {signal.SIGINT: signal.default_int_handler}
    taken = {}
    for signum in SIGNALS:
        current = signal.getsignal(signum)
        if current is defaults.get(signum, signal.SIG_DFL):
            taken[signum] = signal.signal(signum, lambda number, frame: deferred.note(number))
    try:
        yield deferred
    finally:
        deferred.close()
        for signum, previous in taken.items():
            signal.signal(signum, previous)
