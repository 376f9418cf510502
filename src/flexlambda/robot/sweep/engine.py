"""Where a sweep's runs go: this machine's warm worker processes, or a Dask cluster; and the collect loop.

On this machine (the default) the runs go to a ``pool.WorkerPool``: worker
processes that keep the system's FMUs loaded from run to run, started in
well under a second. A worker that dies or hangs with a run in hand is
replaced and the run goes once more to a fresh worker, then is recorded as
failed with the reason.

On an existing Dask cluster (``--scheduler``) each run is a task in a worker
*process* with one thread (Python FMUs share the interpreter of the process
that loads them, so two runs never share a process at once), on that
worker's warm system too. A worker that dies mid-run is restarted by its
nanny and the scheduler hands its task to another worker; a task whose
workers died ``allowed-failures + 1`` times is given up (``KilledWorker``) and
recorded as a failed run.
"""
from __future__ import annotations

import socket
import sys
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Callable, Iterator

from ...cosim.errors import UserError
from .runs import RunSpec, execute, failed_row, pooled

RETRIES = 2  # Dask retries of a task that raised (execute itself only raises when its worker is broken)
CONNECT_TIMEOUT_S = 10


@contextmanager
def dask_client(scheduler: str) -> Iterator:
    """A dask.distributed Client connected to ``scheduler`` (one line of reason when it cannot connect)."""
    from dask.distributed import Client

    _check_reachable(scheduler)
    try:
        client = Client(scheduler, timeout=f"{CONNECT_TIMEOUT_S}s", set_as_default=False)
    except Exception as exc:  # OSError, TimeoutError, ValueError for a malformed address
        reason = " ".join(str(exc).split()) or type(exc).__name__
        raise UserError(f"--scheduler {scheduler}: cannot connect ({reason})") from None
    try:
        yield client
    finally:
        client.close()


def _check_reachable(address: str) -> None:
    """Fail at once on a TCP address nobody listens on (Dask's own connect retries until its timeout)."""
    scheme, _, rest = address.partition("://")
    host, _, port = rest.rpartition(":")
    if scheme != "tcp" or not host or not port.isdigit():
        return  # another transport, or an address for Dask to judge
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=CONNECT_TIMEOUT_S).close()
    except OSError as exc:
        raise UserError(f"--scheduler {address}: cannot connect ({exc.strerror or exc})") from None


@dataclass
class Collected:
    submitted: int = 0
    rows: list[dict] = field(default_factory=list)
    lost: list[tuple[str, str]] = field(default_factory=list)  # (run id, reason) of runs with no row


class _Collector:
    """Each arriving row stored at once, counted, and shown on the progress bar."""

    def __init__(self, total: int, store, progress: bool, on_row, handle):
        from tqdm import tqdm

        self.collected = Collected(submitted=total)
        self.store, self.on_row, self.handle, self.failures = store, on_row, handle, 0
        self.bar = tqdm(total=total, desc="sweep", unit="run", file=sys.stderr, disable=not progress,
                        dynamic_ncols=True)

    def row(self, row: dict) -> None:
        self.store.write(row)
        self.collected.rows.append(row)
        if row["status"] != "ok":
            self.failures += 1
            self.bar.set_postfix(failed=self.failures)
        self.bar.update()
        if self.on_row is not None:
            self.on_row(row, self.handle)

    def lost(self, spec: RunSpec, reason: str) -> None:
        self.collected.lost.append((spec.run_id, reason))
        self.bar.update()

    def close(self) -> Collected:
        self.bar.close()
        return self.collected


def run_local(workers: int, specs: list[RunSpec], store, *, progress: bool = True, timeout: float | None = None,
              on_row: Callable[[dict, object], None] | None = None) -> Collected:
    """``specs`` on a WorkerPool of ``workers`` processes; each row stored as it arrives.
    ``on_row(row, pool)`` is called after each stored row."""
    from .pool import WorkerPool

    with WorkerPool(min(workers, len(specs)) or 1, timeout=timeout) as pool:
        collector = _Collector(len(specs), store, progress, on_row, pool)
        try:
            for done in pool.run(pooled, specs):
                if done.ok:
                    collector.row(done.value)
                elif done.crashed is not None:
                    row = failed_row(done.item, done.crashed)
                    collector.row(row)
                elif done.interrupted:
                    collector.lost(done.item, "interrupted (Ctrl-C)")
                else:  # pooled() itself failed: the run could not start in the worker
                    collector.lost(done.item, done.error)
        finally:
            collected = collector.close()
    return collected


def run_on(client, specs: list[RunSpec], store, *, progress: bool = True,
           on_row: Callable[[dict, object], None] | None = None) -> Collected:
    """Submit ``specs`` to a Dask ``client``, store each row as it arrives, and return what came back."""
    from dask.distributed import as_completed
    from distributed.scheduler import KilledWorker

    futures = {}
    for spec in specs:
        future = client.submit(execute, spec, key=f"flexlambda-run-{spec.run_id}", retries=RETRIES)
        futures[future] = spec
    collector = _Collector(len(futures), store, progress, on_row, client)
    try:
        for future in as_completed(list(futures), loop=client.loop):
            spec = futures.pop(future)
            try:
                row = future.result()
            except KilledWorker:
                row = failed_row(spec, "the worker process died each time it ran this run "
                                       "(as often as the scheduler's allowed-failures permit)")
            except Exception as exc:  # the task itself could not run (e.g. the package is missing on a worker)
                collector.lost(spec, " ".join(f"{type(exc).__name__}: {exc}".split()))
                continue
            finally:
                future.release()
            collector.row(row)
    finally:
        collected = collector.close()
    return collected
