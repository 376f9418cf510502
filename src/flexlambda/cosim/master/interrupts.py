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
check, and Python never even runs the handler: handlers run only between
bytecodes of the main thread, which is stuck in C. So the requests are read
from the interpreter's wakeup file descriptor (``signal.set_wakeup_fd``, which
the C-level handler writes to at once) by a watchdog thread: when the loop
has not taken a request within ``grace`` seconds, the watchdog calls
``on_hang`` (the run's last words: rows on disk, safe state, one line) and
ends the process with the request's exit status. A second request during the
grace period escalates at once.
"""
from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import threading
from dataclasses import dataclass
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
        self.taken_hook: Callable[[], None] | None = None  # the compiled watchdog's, when it watches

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
            if self.taken_hook is not None:
                self.taken_hook()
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


@dataclass
class LastWords:
    """What the compiled loop's watchdog (kernel/stop_watchdog.c) writes when a step hangs: one line and
    the summary, each with ``%s`` where the signal's name goes (any other ``%`` doubled)."""

    line: str
    summary_path: str | None = None
    summary: str | None = None


@contextlib.contextmanager
def deferred_interrupt(grace: float = DEFAULT_GRACE, on_hang: Callable[[StopRequested], None] | None = None,
                       native=None, last_words: LastWords | None = None):
    """The stop signals become a flag for the duration (only in the main thread, where handlers can be set).

    A signal whose handler somebody else has set (not Python's default) is
    left to them. With ``native`` (the compiled loop's library, which holds
    the GIL while it steps) the watchdog is its C thread, with ``last_words``;
    otherwise a Python thread that calls ``on_hang``.
    """
    deferred = DeferredInterrupt(grace, on_hang if native is None else None)
    if threading.current_thread() is not threading.main_thread():
        yield deferred
        return
    defaults = {signal.SIGINT: signal.default_int_handler}
    taken = {}
    for signum in SIGNALS:
        current = signal.getsignal(signum)
        if current is defaults.get(signum, signal.SIG_DFL):
            # the watchdog thread notes the request (below); the Python-level handler only keeps
            # the default action (KeyboardInterrupt, or death) from happening
            # the Python thread notes the request (below); in the compiled loop the handler does, when the
            # loop runs Python again, and the C thread watches the time
            taken[signum] = signal.signal(signum, (lambda number, frame: None) if native is None else
                                          (lambda number, frame: deferred.note(number)))
    if not taken:
        yield deferred
        return
    reader, writer = os.pipe()
    os.set_blocking(writer, False)
    previous_fd = signal.set_wakeup_fd(writer, warn_on_full_buffer=False)
    watchdog = None
    if native is not None and last_words is not None:
        native.fx_watchdog_start(reader, ctypes.c_double(grace), _c(last_words.line),
                                 _c(last_words.summary_path), _c(last_words.summary))
        deferred.taken_hook = native.fx_watchdog_taken
    else:
        watchdog = threading.Thread(target=_read_requests, args=(reader, deferred, set(taken)), daemon=True,
                                    name="flexlambda-stop-requests")
        watchdog.start()
    try:
        yield deferred
    finally:
        deferred.close()
        signal.set_wakeup_fd(previous_fd)
        for signum, previous in taken.items():
            signal.signal(signum, previous)
        os.close(writer)  # ends the watchdog's read (Python's, or the C thread's poll: no waiting out its timeout)
        if watchdog is None:
            native.fx_watchdog_stop()
        if watchdog is not None:
            watchdog.join(timeout=1.0)
        os.close(reader)


def _c(text: str | None):
    return None if text is None else text.encode()


def _read_requests(reader: int, deferred: DeferredInterrupt, ours: set[int]) -> None:
    """The watchdog thread: every byte on the wakeup pipe is a signal's number."""
    while True:
        try:
            data = os.read(reader, 64)
        except OSError:
            return
        if not data:
            return
        for signum in data:
            if signum in ours:
                deferred.note(signum)
