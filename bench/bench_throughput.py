"""How fast flexlambda runs co-simulations, in one table: sweeps, one run by phase, the loop, libcosim.

    python bench/bench_throughput.py [--runs 200] [--repeat 5] [--ssp BUILT.ssp] [--native-ssp NATIVE.ssp]
                                     [--skip phases,libcosim]

Every figure is of the 0.9 s closed loop of the `combined` task with nlc-dob
(1 ms steps, 900 steps, Gauss-Seidel), on the project's system (built from the
current sources on first use) unless --ssp names another.

- **Sweep runs per minute**, with 1 and with 2 local warm workers
  (sweep/pool.py; the FMUs loaded once per worker and reset between runs):
  a Monte Carlo sweep of --runs runs, the friction level and the EE force
  amplitude each drawn within ±50 % (what a robustness study varies; the
  plant's EE mass would change the strip and its eigendecomposition per run,
  docs/sweep.md). *whole*: from the start of the worker processes to the last
  stored row (every worker's start and first FMU load included); *sustained*:
  the runs after each worker's first over the time from the first row to the
  last; a run's median wall and CPU time (its worker's user + system time
  for the run, which moves little with the machine's other load), and the
  workers' CPU time in all (their start and FMU loading included). With --native-ssp (default: the
  native flavour next to the system, ``native/LambdaRobot.ssp``, if built) the
  same sweeps on the native FMUs.
- **One run as a process**, ``flexlambda run`` whole and by phase (start,
  imports, unpack, instantiate, init, loop, write, other, exit): the
  measurement of bench/bench_startup.py, medians of --repeat runs.
- **The loop per step**: the loop's wall time over its 900 steps, the fastest
  of --repeat warm runs in this process.
- **libcosim** on the same .ssp (bench/bench_cosim.py's libcosimpy child): its
  time per step after the first.

On a shared machine every wall figure grows with the others' load: the
header prints the load average, and the CPU figures say what the runs cost.
"""
from __future__ import annotations

import argparse
import os
import resource
import statistics
import sys
import tempfile
import time
from pathlib import Path

BENCH = Path(__file__).resolve().parent
sys.path.insert(0, str(BENCH))

from flexlambda.robot.sweep.engine import run_local  # noqa: E402
from flexlambda.robot.sweep.runner import SweepConfig, plan  # noqa: E402
from flexlambda.robot.sweep.space import make_space  # noqa: E402
from flexlambda.robot.sweep.store import RunStore  # noqa: E402

SCENARIO, CONTROLLER, STEPS = "combined", "nlc-dob", 900
VARIED = ["friction.Fc,friction.Fs=uniform%:50", "load.A_step,load.A_sin=uniform%:50"]
TARGETS = {"python": 1000, "native": 3000}  # sweep runs per minute on 2 workers (issue 17)


def children_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def sweep(ssp: Path, runs: int, workers: int, scratch: Path) -> dict:
    """One Monte Carlo sweep of ``runs`` runs on ``workers`` local warm workers."""
    out = scratch / f"sweep-{ssp.parent.name}-{workers}"
    config = SweepConfig(space=make_space(sample=VARIED, samples=runs, seed=workers), controllers=[CONTROLLER],
                         out=out, ssp=ssp, scenario=SCENARIO)
    _, specs = plan(config)
    store = RunStore(out)
    store.create()
    arrivals = []
    cpu, start = children_cpu(), time.perf_counter()
    collected = run_local(workers, specs, store, progress=False,
                          on_row=lambda row, pool: arrivals.append(time.perf_counter()))
    whole = time.perf_counter() - start
    cpu = children_cpu() - cpu  # the pool's workers have been joined: their time is in
    failed = [row for row in collected.rows if row["status"] != "ok"]
    if failed or collected.lost or len(collected.rows) != runs:
        raise SystemExit(f"sweep on {ssp}: {len(failed)} failed, {len(collected.lost)} lost "
                         f"(first: {(failed[0]['reason'] if failed else collected.lost[:1])})")
    later = runs - workers  # the runs after each worker's first, which loaded its FMUs
    sustained = 60 * later / (arrivals[-1] - arrivals[workers - 1]) if later > 0 else float("nan")
    return {"whole_s": whole, "per_minute": 60 * runs / whole, "sustained": sustained, "cpu_s": cpu,
            "median_run": statistics.median(row["wall_time_s"] for row in collected.rows),
            "median_cpu": statistics.median(row["cpu_time_s"] for row in collected.rows)}


def loop_per_step(ssp: Path, repeat: int) -> float:
    from flexlambda.robot.study.cosim_profile import robot_cosimulate

    runs = [robot_cosimulate(ssp, scenario=SCENARIO, controller=CONTROLLER, stop=0.9, warm=True).summary
            for _ in range(repeat + 1)][1:]  # the first loads the FMUs
    return min(s["loop_wall_time_s"] / s["steps"] for s in runs)


def process_phases(ssp: Path, repeat: int, scratch: Path) -> tuple[list[float], dict[str, float]]:
    """bench_startup's measurement: whole-process walls, and the median wall of each phase."""
    import bench_startup

    out = scratch / "run"
    bench_startup.whole_process(ssp, out)  # warm-up: the OS's file caches
    wholes, driven = [], []
    for _ in range(repeat):
        wholes.append(bench_startup.whole_process(ssp, out)[0])
        driven.append(bench_startup.phases(ssp, out, scratch))
    return wholes, {phase: statistics.median(r.get(phase, (0.0, 0.0))[0] for r in driven)
                    for phase in bench_startup.PHASES}


def libcosim_per_step(ssp: Path, repeat: int) -> float | str:
    try:
        import bench_cosim
        return bench_cosim.libcosim(ssp, SCENARIO, repeat)["per_step_s"]
    except (ImportError, SystemExit) as exc:  # libcosimpy not installed, or it failed
        return f"not available ({' '.join(str(exc).split())[:80]})"


def native_system(given: str | None, ssp: Path) -> Path | None:
    if given:
        return Path(given)
    beside = ssp.parent / "native" / "LambdaRobot.ssp"
    return beside if beside.is_file() else None


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=200, help="runs per sweep (default 200)")
    parser.add_argument("--repeat", type=int, default=5, help="repeats of the single-run figures (default 5)")
    parser.add_argument("--ssp", help="the system (default: the project's, built first if needed)")
    parser.add_argument("--native-ssp", help="the native flavour of the system (default: native/ beside it)")
    parser.add_argument("--skip", default="", help="comma-separated: phases, libcosim")
    args = parser.parse_args()
    skip = set(filter(None, args.skip.split(",")))
    from flexlambda.robot.project import default_system

    ssp = Path(args.ssp) if args.ssp else default_system()
    native = native_system(args.native_ssp, ssp)
    print(f"{ssp}; {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at the start")
    print(f"every run: {SCENARIO}, {CONTROLLER}, 0.9 s closed loop in {STEPS} steps of 1 ms")
    rows = []
    with tempfile.TemporaryDirectory(prefix="bench_throughput_") as tmp:
        scratch = Path(tmp)
        flavours = [("python", ssp)] + ([("native", native)] if native is not None else [])
        for flavour, system in flavours:
            for workers in (1, 2):
                s = sweep(system, args.runs, workers, scratch)
                target = f"target >= {TARGETS[flavour]}" if workers == 2 else ""
                rows.append((f"sweep, {flavour} FMUs, {workers} worker{'s' * (workers > 1)}",
                             f"{s['per_minute']:.0f} runs/min whole ({args.runs} runs in {s['whole_s']:.1f} s), "
                             f"{s['sustained']:.0f} runs/min sustained; a run's median: {s['median_run'] * 1e3:.0f} "
                             f"ms wall, {s['median_cpu'] * 1e3:.0f} ms CPU (the workers' CPU in all: "
                             f"{s['cpu_s']:.1f} s)", target))
        if native is None:
            rows.append(("sweep, native FMUs", "not built (no native/LambdaRobot.ssp beside the system; "
                                               "give --native-ssp)", ""))
        if "phases" not in skip:
            wholes, phases = process_phases(ssp, args.repeat, scratch)
            rows.append(("one `flexlambda run`, whole process",
                         f"{statistics.median(wholes) * 1e3:.0f} ms (median of {args.repeat})", "target <= 300 ms"))
            rows.append(("  by phase [ms]", ", ".join(f"{p} {v * 1e3:.0f}" for p, v in phases.items()), ""))
        per_step = loop_per_step(ssp, args.repeat)
        rows.append(("the loop per step (ours)", f"{per_step * 1e6:.1f} µs", ""))
        if "libcosim" not in skip:
            theirs = libcosim_per_step(ssp, args.repeat)
            rows.append(("libcosim per step, same .ssp", f"{theirs * 1e6:.1f} µs (ours / libcosim "
                         f"{per_step / theirs:.2f})" if isinstance(theirs, float) else theirs, ""))
    width = max(len(r[0]) for r in rows)
    print(f"load average {os.getloadavg()[0]:.1f} at the end")
    for name, value, target in rows:
        print(f"{name:<{width}}  {value}" + (f"  [{target}]" if target else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
