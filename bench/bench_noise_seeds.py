"""How much a run on the sensors depends on its noise: the study's tasks over several noise seeds.

    python bench/bench_noise_seeds.py [--seeds 10] [--controllers lq-kf nlc-kf] [--scenarios ...]
                                      [--modes 1 3] [--param C.V=X ...] [--workers 2]

On the sensors (``controller.measurement=sensors``) the gauges' noise is a
function of ``noise_seed`` (sensors.ssv, default 1), and the encoders round
the state to 1 µm, so a run is one draw of a random experiment: its max
e-abs is the largest value of a noise-driven error, and a last-bit change
anywhere upstream (another BLAS, another cache) turns into other readings
and another draw. This table runs the monolithic reference with the seeds
1..N and prints, per scenario x controller (and plant, ``plant.n_modes``,
when there are several; the controller keeps its one mode), max e-abs [mm]
with the shipped seed 1, the median, the smallest and the largest over the
seeds, the peak drive force's range [N], the longest time at the drive
limit [ms] and the runs that left the workspace. With more than one of ``--modes``, the last column
counts the seeds whose run is not stable next to the same seed's run on the
first plant (study/stability.py, the rule of bench_plant_modes.py).
docs/results.md ("The noise's share") quotes these tables.
"""
from __future__ import annotations

import argparse
import os
import statistics
from concurrent.futures import ProcessPoolExecutor

import flexlambda  # noqa: F401  first: it sets one BLAS thread before numpy loads, as the command line runs

from bench_plant_modes import one_run  # noqa: E402
from flexlambda.robot.study.stability import instability  # noqa: E402
from flexlambda.robot.study.system import SCENARIOS  # noqa: E402


def _run(job):
    scenario, controller, n_modes, seed, extra = job
    return one_run(scenario, controller, n_modes, [f"plant.noise_seed={seed}", *extra])


def unstable_seeds(runs: list, first: list) -> int:
    """How many seeds' runs are not stable next to the same seed's run on the first plant."""
    return sum(isinstance(run, str) or isinstance(base, str) or instability(run, base) is not None
               for run, base in zip(runs, first))


def row(label: str, runs: list, verdict: str) -> str:
    finished = [r for r in runs if not isinstance(r, str)]
    failed = len(runs) - len(finished)
    if not finished:
        return f"| {label} | all {failed} diverge | | | | | | {failed} |{verdict}"
    errors = [r["e_abs_max"] * 1e3 for r in finished]
    forces = [r["u_peak"] for r in finished]
    limit = max(r["time_at_limit_s"] for r in finished) * 1e3
    first = "diverges" if isinstance(runs[0], str) else f"{errors[0]:.3f}"
    return (f"| {label} | {first} | {statistics.median(errors):.3f} | {min(errors):.3f} | {max(errors):.3f} | "
            f"{min(forces):.1f}-{max(forces):.1f} | {limit:.0f} | {failed} |{verdict}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10, help="seeds 1..N (default 10)")
    parser.add_argument("--controllers", nargs="+", default=["lq-kf", "nlc-kf"])
    parser.add_argument("--scenarios", nargs="+", default=list(SCENARIOS))
    parser.add_argument("--modes", type=int, nargs="+", default=[1],
                        help="the plant's numbers of modes (default 1; the first is the reference of the verdict)")
    parser.add_argument("--param", action="append", default=[], metavar="COMPONENT.VARIABLE=VALUE",
                        help="a further override of every run (repeatable)")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    args = parser.parse_args()
    if args.seeds < 1:
        parser.error("--seeds: need at least 1")
    seeds = range(1, args.seeds + 1)
    cases = [(s, c, n) for s in args.scenarios for c in args.controllers for n in args.modes]
    jobs = [(s, c, n, seed, tuple(args.param)) for s, c, n in cases for seed in seeds]
    with ProcessPoolExecutor(max(1, args.workers)) as pool:
        results = list(pool.map(_run, jobs))
    runs = {case: results[i * args.seeds:(i + 1) * args.seeds] for i, case in enumerate(cases)}
    several = len(args.modes) > 1
    print(f"max e-abs [mm] over the noise seeds 1..{args.seeds} (monolithic reference, sensors, 150 N limit)\n")
    print("| scenario | controller |" + (" modes |" if several else "") + " seed 1 | median | smallest | largest "
          "| peak force [N] | longest at limit [ms] | diverged |" + (" not stable |" if several else ""))
    print("|---|---|" + ("---:|" if several else "") + "---:|" * 7 + ("---:|" if several else ""))
    for scenario, controller, n in cases:
        verdict = ""
        if several:
            first = runs[(scenario, controller, args.modes[0])]
            verdict = " — |" if n == args.modes[0] else \
                f" {unstable_seeds(runs[(scenario, controller, n)], first)} of {args.seeds} |"
        label = f"{scenario} | {controller}" + (f" | {n}" if several else "")
        print(row(label, runs[(scenario, controller, n)], verdict))


if __name__ == "__main__":
    main()
