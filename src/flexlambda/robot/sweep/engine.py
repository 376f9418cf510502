"""Dask for a sweep: the embedded LocalCluster or an existing scheduler, and the submit/collect loop.

Worker *processes* with one thread each: Python FMUs share the interpreter of
the process that loads them, so two runs never share a process at once. A
worker that dies mid-run (killed, out of memory) is restarted by its nanny and
the scheduler hands its task to another worker; a task whose workers died
``ALLOWED_FAILURES + 1`` times is given up (``KilledWorker``) and recorded as a
failed run. The embedded cluster listens on loopback addresses only (free
ports), and starts no dashboard.
"""
from __future__ import annotations

import logging
import os
import socket
import sys
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Callable, Iterator

from ...cosim.errors import UserError
from .runs import RunSpec, execute, failed_row

ALLOWED_FAILURES = 3  # worker deaths a task survives (the scheduler's allowed-failures)
RETRIES = 2  # Dask retries of a task that raised (execute itself only raises when its worker is broken)
CONNECT_TIMEOUT_S = 10


@contextmanager
def dask_client(scheduler: str | None = None, workers: int | None = None) -> Iterator:
    """A dask.distributed Client: connected to ``scheduler``, or to a new LocalCluster of ``workers``."""
    import dask
    from dask.distributed import Client, LocalCluster

    if scheduler:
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
        return
    n = workers or os.cpu_count() or 1
    with dask.config.set({"distributed.scheduler.allowed-failures": ALLOWED_FAILURES}):
        # No dashboard; the scheduler's HTTP endpoint (health, metrics) Dask always starts goes to a
        # free loopback port instead of 8787, which another cluster on this machine may hold.
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                               dashboard_address=None, silence_logs=logging.ERROR,
                               scheduler_kwargs={"dashboard": False, "dashboard_address": "127.0.0.1:0"})
    try:
        with Client(cluster, set_as_default=False) as client:
            yield client
    finally:
        cluster.close()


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


def run_on(client, specs: list[RunSpec], store, *, progress: bool = True,
           on_row: Callable[[dict, object], None] | None = None) -> Collected:
    """Submit ``specs``, store each row as it arrives, and return what came back."""
    from dask.distributed import as_completed
    from distributed.scheduler import KilledWorker
    from tqdm import tqdm

    collected = Collected()
    futures = {}
    for spec in specs:
        future = client.submit(execute, spec, key=f"flexlambda-run-{spec.run_id}", retries=RETRIES)
        futures[future] = spec
    collected.submitted = len(futures)
    failures = 0
    with tqdm(total=len(futures), desc="sweep", unit="run", file=sys.stderr, disable=not progress,
              dynamic_ncols=True) as bar:
        for future in as_completed(list(futures), loop=client.loop):
            spec = futures.pop(future)
            try:
                row = future.result()
            except KilledWorker:
                row = failed_row(spec, f"the worker process died each of the {ALLOWED_FAILURES + 1} "
                                       "times it ran this run")
            except Exception as exc:  # the task itself could not run (e.g. the package is missing on a worker)
                collected.lost.append((spec.run_id, " ".join(f"{type(exc).__name__}: {exc}".split())))
                bar.update()
                continue
            finally:
                future.release()
            store.write(row)
            collected.rows.append(row)
            if row["status"] != "ok":
                failures += 1
                bar.set_postfix(failed=failures)
            bar.update()
            if on_row is not None:
                on_row(row, client)
    return collected
