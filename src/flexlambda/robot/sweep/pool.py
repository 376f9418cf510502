"""Worker processes that stay warm: the machinery of ``flexlambda sweep`` and ``flexlambda paper`` on this machine.

``WorkerPool(n).run(function, items)`` runs ``function(item)`` for every item
in ``n`` spawned worker processes, one item at a time per worker (the Python
FMUs of a process share its interpreter), and yields each outcome as it
arrives. A worker lives for the whole pool: what it loads for its first item
(the co-simulation's FMUs: cosim/master/warm.py) serves all its later ones.

Faults cost the item, never the pool:

- ``function`` raising is that item's outcome (``Done.error``, one line); it
  is not retried, as it would raise again.
- A worker that dies with an item in hand (a crash in an FMU's native code,
  SIGKILL, out of memory) or holds it longer than ``timeout`` seconds (then it
  is killed: a hang) is replaced by a fresh process, and the item runs once
  more there (``retries``); when that fails too, its outcome is
  ``Done.crashed`` with the reason. Only the item in hand is affected: a
  worker is given its next item when it has returned the last.
- An item stopped by Ctrl-C (``KeyboardInterrupt`` inside ``function``) is
  ``Done.interrupted``: no outcome at all, for the caller to run again later.

Workers are spawned (fresh interpreters: nothing of the parent's state is
inherited by the FMUs) and die with the pool's process (PR_SET_PDEATHSIG on
Linux), so a killed sweep leaves no worker behind.
"""
from __future__ import annotations

import collections
import contextlib
import os
import signal
import time
from dataclasses import dataclass
from typing import Any, Callable, Iterable, Iterator

DEFAULT_RETRIES = 1  # a task whose worker died runs once more on a fresh worker
POLL_S = 0.5  # how often the timeouts are checked while every worker is busy


@dataclass
class Done:
    item: Any
    value: Any = None
    error: str | None = None  # function(item) raised: the reason, one line
    crashed: str | None = None  # its worker died (or hung) every time it ran it
    interrupted: bool = False  # stopped by Ctrl-C: no outcome
    worker: int | None = None  # the pid of the worker that returned it

    @property
    def ok(self) -> bool:
        return self.error is None and self.crashed is None and not self.interrupted


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def _die_with_parent(parent: int) -> None:
    """Linux: be killed when the pool's process dies (e.g. a sweep killed mid-run)."""
    try:
        import ctypes
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        return
    if os.getppid() != parent:  # the parent died before prctl took effect
        os._exit(1)


def _worker_main(connection, parent: int) -> None:
    """A worker's life: items in, outcomes out, until the pool closes the pipe."""
    _die_with_parent(parent)
    connection.send(("ready", None))  # a task's time limit starts now, not while the interpreter started
    while True:
        try:
            message = connection.recv()
        except (EOFError, OSError, KeyboardInterrupt):
            return
        if message is None:
            return
        function, item = message
        try:
            outcome = ("ok", function(item))
        except KeyboardInterrupt:
            outcome = ("interrupted", None)
        except BaseException as exc:  # everything is this item's failure, not the worker's
            outcome = ("error", _one_line(exc))
        try:
            connection.send(outcome)
        except Exception as exc:  # e.g. a value that cannot be pickled
            connection.send(("error", f"cannot return the result: {_one_line(exc)}"))


def _death(process) -> str:
    code = process.exitcode
    if code is None:
        return "the worker process stopped answering"
    if code < 0:
        number = -code
        name = signal.Signals(number).name if number in signal.valid_signals() else f"signal {number}"
        return f"the worker process died of {name}"
    return f"the worker process ended with status {code}"


@contextlib.contextmanager
def _environment(values: dict[str, str]):
    """``values`` in os.environ for the duration: a spawned process starts with them (before any import)."""
    before = {name: os.environ.get(name) for name in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for name, value in before.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value


class _Worker:
    def __init__(self, context, env: dict[str, str]):
        self.connection, theirs = context.Pipe()
        self.process = context.Process(target=_worker_main, args=(theirs, os.getpid()), daemon=True,
                                       name="flexlambda-worker")
        with _environment(env):
            self.process.start()
        theirs.close()
        self.task = None  # (item, attempts) in hand
        self.started = 0.0
        self.ready = False  # the process has started and said so

    @property
    def pid(self) -> int:
        return self.process.pid

    def give(self, function, task) -> None:
        self.task, self.started = task, time.monotonic()
        self.connection.send((function, task[0]))

    def kill(self) -> None:
        if self.process.is_alive():
            self.process.kill()
        self.process.join(5)
        self.connection.close()

    def close(self) -> None:
        try:
            self.connection.send(None)
        except OSError:
            pass
        self.process.join(5)
        if self.process.is_alive():
            self.kill()
        self.connection.close()


class WorkerPool:
    """``workers`` warm processes (started at once, replaced when one dies); a context manager.
    ``env``: variables the workers start with (beside this process's environment)."""

    def __init__(self, workers: int, *, retries: int = DEFAULT_RETRIES, timeout: float | None = None,
                 env: dict[str, str] | None = None):
        import multiprocessing

        if workers < 1:
            raise ValueError(f"need at least one worker, got {workers}")
        self.size, self.retries, self.timeout = workers, retries, timeout
        self._context = multiprocessing.get_context("spawn")
        self._env = dict(env or {})
        self._workers = [_Worker(self._context, self._env) for _ in range(workers)]
        self.replaced = 0  # workers that died or hung and were replaced

    def pids(self) -> list[int]:
        return [worker.pid for worker in self._workers]

    def busy_pids(self) -> list[int]:
        return [worker.pid for worker in self._workers if worker.task is not None]

    def run(self, function: Callable[[Any], Any], items: Iterable) -> Iterator[Done]:
        """``function(item)`` for every item, outcomes in the order they finish."""
        from multiprocessing.connection import wait

        queue = collections.deque((item, 0) for item in items)
        while queue or any(worker.task is not None for worker in self._workers):
            for worker in self._workers:
                if worker.task is None and queue:
                    task = queue.popleft()
                    try:
                        worker.give(function, task)
                    except OSError:  # it died while idle: a fresh one takes the task
                        queue.appendleft(task)
                        self._replace(worker)
            busy = [worker for worker in self._workers if worker.task is not None]
            ready = wait([w.connection for w in busy] + [w.process.sentinel for w in busy],
                         timeout=POLL_S if self.timeout else None)
            for worker in busy:
                if worker.connection in ready or worker.process.sentinel in ready:
                    done = self._collect(worker, queue)
                    if done is not None:
                        yield done
                elif self.timeout and worker.ready and time.monotonic() - worker.started > self.timeout:
                    done = self._lost(worker, queue, f"no result within {self.timeout:g} s (it hung)")
                    if done is not None:
                        yield done

    def _collect(self, worker: _Worker, queue) -> Done | None:
        item, attempts = worker.task
        try:
            kind, value = worker.connection.recv()
        except (EOFError, OSError):
            worker.process.join(5)
            return self._lost(worker, queue, _death(worker.process))
        if kind == "ready":  # its task waited in the pipe until now
            worker.ready, worker.started = True, time.monotonic()
            return None
        worker.task = None
        if kind == "ok":
            return Done(item, value=value, worker=worker.pid)
        if kind == "interrupted":
            return Done(item, interrupted=True, worker=worker.pid)
        return Done(item, error=value, worker=worker.pid)

    def _lost(self, worker: _Worker, queue, reason: str) -> Done | None:
        """The worker died or hung with a task in hand: replace it; run the task again, or give it up."""
        item, attempts = worker.task
        pid = worker.pid
        self._replace(worker)
        if attempts < self.retries:
            queue.appendleft((item, attempts + 1))
            return None
        times = "each of the {} times it ran this".format(attempts + 1) if attempts else "running this"
        return Done(item, crashed=f"{reason} ({times})", worker=pid)

    def _replace(self, worker: _Worker) -> None:
        worker.kill()
        self._workers[self._workers.index(worker)] = _Worker(self._context, self._env)
        self.replaced += 1

    def close(self) -> None:
        for worker in self._workers:
            worker.close()
        self._workers = []

    def __enter__(self) -> "WorkerPool":
        return self

    def __exit__(self, *exc) -> None:
        if exc[0] is not None:  # Ctrl-C or an error here: the workers' runs do not matter any more
            for worker in self._workers:
                worker.kill()
            self._workers = []
        self.close()
