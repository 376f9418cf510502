"""One run of a sweep: its description, its id, and its execution in a worker process.

A worker runs its runs on the system it keeps loaded (cosim/master/warm.py:
the FMUs are loaded once per worker and reset between runs), with the same
result as ``flexlambda run`` of the same point. ``run_in_this_process`` never
raises for a run that fails — an FMU error, a loop that does not settle, a
diverging case — but returns the row with status ``failed`` and the one-line
reason, so the sweep goes on. A run that crashes its worker is the pool's to
handle (pool.py: the run once more on a fresh worker, then a failed row); a
run stopped by Ctrl-C is no result: nothing is stored, and the next
invocation of the sweep runs it again.
"""
from __future__ import annotations

import hashlib
import json
import math
import os
import socket
import time
from dataclasses import dataclass

METRICS = ("e_abs_max", "e_abs_rms", "strain_residual")
REASON_LENGTH = 300


@dataclass(frozen=True)
class RunSpec:
    run_id: str
    sample: int  # index of the parameter point; the same for every controller
    ssp: str
    scenario: str | None
    controller: str | None
    params: tuple[tuple[str, float], ...]
    step: float
    stop: float
    algorithm: str

    def param_texts(self) -> list[str]:
        # repr() round-trips a float exactly, so the run sees the very value in the table.
        return [f"{name}={value!r}" for name, value in self.params]

    def run_command(self, show_ssp: bool = True) -> str:
        """The ``flexlambda run`` command that repeats this run alone (without --ssp: the default system)."""
        words = ["flexlambda run"] + ([f"--ssp {self.ssp}"] if show_ssp else [])
        if self.scenario:
            words.append(f"--scenario {self.scenario}")
        if self.controller:
            words.append(f"--controller {self.controller}")
        words += [f"--step {self.step!r}", f"--stop {self.stop!r}", f"--algorithm {self.algorithm}"]
        words += [f"--param {text}" for text in self.param_texts()]
        return " ".join(words)


def run_id(*, digest: str, scenario: str | None, controller: str | None, params: dict[str, float],
           step: float, stop: float, algorithm: str) -> str:
    """A run's id: a hash of everything that decides its result."""
    key = json.dumps({"system": digest, "scenario": scenario, "controller": controller,
                      "params": sorted((name, repr(float(v))) for name, v in params.items()),
                      "step": repr(float(step)), "stop": repr(float(stop)), "algorithm": algorithm},
                     sort_keys=True)
    return hashlib.sha256(key.encode()).hexdigest()[:16]


def one_line(text: str) -> str:
    line = " ".join(str(text).split())
    return line if len(line) <= REASON_LENGTH else line[:REASON_LENGTH - 3] + "..."


def base_row(spec: RunSpec) -> dict:
    row = {"run_id": spec.run_id, "sample": spec.sample, "controller": spec.controller}
    row.update(dict(spec.params))
    return row


def failed_row(spec: RunSpec, reason: str, wall_time: float = math.nan, cpu_time: float = math.nan) -> dict:
    row = base_row(spec)
    row.update(status="failed", reason=one_line(reason), steps=0, wall_time_s=wall_time, cpu_time_s=cpu_time,
               **{metric: math.nan for metric in METRICS}, worker="")
    return row


class RunInterrupted(RuntimeError):
    """The run was stopped by Ctrl-C: neither a result nor a failure of the run."""


def execute(spec: RunSpec) -> dict:
    """A Dask task: ``run_in_this_process`` in the Dask worker (a crash there is its nanny's to handle)."""
    from ...cosim.master.system import Interrupted

    try:
        return run_in_this_process(spec)
    except (Interrupted, KeyboardInterrupt):
        raise RunInterrupted(f"run {spec.run_id} was interrupted (Ctrl-C)") from None


def pooled(spec: RunSpec) -> dict:
    """A WorkerPool task: ``run_in_this_process``; Ctrl-C as KeyboardInterrupt, which the pool reports."""
    from ...cosim.master.system import Interrupted

    try:
        return run_in_this_process(spec)
    except Interrupted:
        raise KeyboardInterrupt from None


def run_in_this_process(spec: RunSpec) -> dict:
    """Run ``spec`` here, on this process's loaded system; the row of the table (never raises for a failed
    run; raises ``Interrupted`` for Ctrl-C)."""
    start, cpu = time.perf_counter(), time.process_time()
    from ...cosim.errors import UserError
    from ...cosim.master.system import Interrupted
    from ..study.cosim_profile import robot_cosimulate

    where = f"{socket.gethostname()}:{os.getpid()}"
    try:
        result = robot_cosimulate(spec.ssp, scenario=spec.scenario, controller=spec.controller,
                                  params=spec.param_texts(), step=spec.step, stop=spec.stop,
                                  algorithm=spec.algorithm, warm=True)
    except Interrupted:
        raise  # no row
    except UserError as exc:  # CosimulationError included: an FMU error, a loop that does not settle
        row = failed_row(spec, str(exc), time.perf_counter() - start, time.process_time() - cpu)
        row["worker"] = where
        return row
    except Exception as exc:  # anything else a run can raise is still this run's failure, not the sweep's
        row = failed_row(spec, f"{type(exc).__name__}: {exc}", time.perf_counter() - start,
                         time.process_time() - cpu)
        row["worker"] = where
        return row
    summary = result.summary
    row = base_row(spec)
    metrics = {metric: float(summary.get(metric, math.nan)) for metric in METRICS}
    status, reason = "ok", ""
    if not math.isfinite(metrics["e_abs_max"]):
        status, reason = "failed", "diverged: the tracking error is not finite"
    row.update(status=status, reason=reason, steps=int(summary.get("steps", 0)),
               wall_time_s=time.perf_counter() - start, cpu_time_s=time.process_time() - cpu, **metrics,
               worker=where)
    return row
