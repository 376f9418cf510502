"""Throughput of `flexlambda sweep` (runs per minute) with 1 and with 2 workers, and the parallel efficiency.

Usage: python bench/bench_sweep.py [--runs 16] [--repeat 2] [--stop 0.9] [--ssp build/LambdaRobot.ssp]

Each worker count gets its own embedded LocalCluster (started before the
clock), a warm-up of one run per worker, then Monte Carlo sweeps of --runs
runs of the `combined` scenario with nlc-mdob into fresh folders; the figure
is the wall time from the first submission to the last stored row, the best
of --repeat sweeps (1 and 2 workers alternate, so a burst of other load on
the machine hits both alike). Parallel efficiency = T(1 worker) / (2 *
T(2 workers)); the target on this 2-core machine is >= 80 %. The median
wall time of one run, alone and side by side, tells contention for the cores
(other processes, memory) from overhead of the scheduling.
"""
from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

from flexlambda.robot.sweep import SweepConfig, run_sweep
from flexlambda.robot.sweep.engine import dask_client
from flexlambda.robot.sweep.space import make_space

ROOT = Path(__file__).resolve().parents[1]


def system(path: str | None, scratch: Path) -> Path:
    if path:
        return Path(path)
    built = ROOT / "build" / "LambdaRobot.ssp"
    if built.is_file():
        return built
    from flexlambda.robot.fmus.build_command import build_all
    return build_all(scratch / "build")["ssp"]


def sweep(ssp: Path, out: Path, runs: int, seed: int, stop: float, client) -> tuple[float, float]:
    """(wall time of the sweep, median wall time of one run)."""
    config = SweepConfig(space=make_space(sample=["friction.Fc=uniform%:50", "load.A_step=uniform%:50"],
                                          samples=runs, seed=seed),
                         controllers=["nlc-mdob"], out=out, ssp=ssp, scenario="combined", stop=stop)
    start = time.perf_counter()
    outcome = run_sweep(config, client=client, progress=False, report=False)
    elapsed = time.perf_counter() - start
    failed = [row for row in outcome.rows if row["status"] != "ok"]
    if failed or len(outcome.rows) != runs:
        raise SystemExit(f"the benchmark sweep did not finish cleanly: {failed[:1] or outcome.lost[:1]}")
    return elapsed, statistics.median(row["wall_time_s"] for row in outcome.rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=16)
    parser.add_argument("--repeat", type=int, default=2)
    parser.add_argument("--stop", type=float, default=0.9)
    parser.add_argument("--ssp")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="bench_sweep_") as tmp:
        scratch = Path(tmp)
        ssp = system(args.ssp, scratch)
        times = {1: [], 2: []}
        for attempt in range(args.repeat):
            for workers in (1, 2):
                with dask_client(workers=workers) as client:
                    sweep(ssp, scratch / f"warm{workers}-{attempt}", workers, seed=1000 + workers, stop=args.stop,
                          client=client)
                    times[workers].append(sweep(ssp, scratch / f"timed{workers}-{attempt}", args.runs,
                                                seed=10 * attempt + workers, stop=args.stop, client=client))
        best = {workers: min(found) for workers, found in times.items()}
        for workers, (elapsed, one_run) in best.items():
            print(f"{workers} worker{'s' if workers > 1 else ''}: {args.runs} runs of {args.stop:g} s in "
                  f"{elapsed:.1f} s = {60 * args.runs / elapsed:.1f} runs/minute "
                  f"(median run {one_run:.2f} s, process start included; sweeps: "
                  f"{', '.join(f'{t:.1f} s' for t, _ in times[workers])})")
        efficiency = best[1][0] / (2 * best[2][0])
        print(f"parallel efficiency with 2 workers: {100 * efficiency:.0f} % (target >= 80 %); "
              f"cores: {os.cpu_count()}, load average now: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
