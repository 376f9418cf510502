"""``flexlambda sweep``: a parameter study of the co-simulated system on Dask.

    flexlambda sweep --scenario S --controller C[,C...]
        (--grid COMPONENT.PARAM=LO:HI:N ... | --sample COMPONENT.PARAM=DIST ... --samples N [--seed K])
        [--scheduler tcp://HOST:PORT | --workers N [--run-timeout S]] [--out DIR] [--ssp PATH] [--step H] [--stop T]

Writes DIR/runs/<run id>.json per finished run, DIR/runs.csv, DIR/summary.md
and DIR/figures/*.png. The same command into the same DIR runs only what is
missing.
"""
from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

from ...cosim.errors import UserError
from .runner import DEFAULT_ALGORITHM, SweepConfig, run_sweep
from .space import make_space


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenario", help="the system's parameter set scenario_S.ssv to apply (e.g. combined)")
    parser.add_argument("--controller", help="controller(s), comma-separated: every point runs with each")
    parser.add_argument("--grid", action="append", default=[], metavar="COMPONENT.PARAM=LO:HI:N",
                        help="N values from LO to HI (LO%%:HI%%:N: relative to the nominal value); "
                             "every combination of the --grid options runs (repeatable)")
    parser.add_argument("--sample", action="append", default=[], metavar="COMPONENT.PARAM=DIST",
                        help="draw the parameter from DIST: uniform:LO:HI, normal:MEAN:STD, uniform%%:P "
                             "(±P %% around nominal), normal%%:P (std P %% of nominal); A.X,B.Y=uniform%%:P "
                             "draws one relative factor for both (repeatable)")
    parser.add_argument("--samples", type=int, help="number of Monte Carlo draws (with --sample)")
    parser.add_argument("--seed", type=int, help="seed of the draws (default 0)")
    parser.add_argument("--scheduler", metavar="ADDRESS",
                        help="run on an existing Dask cluster (tcp://HOST:PORT of its `dask scheduler`)")
    parser.add_argument("--workers", type=int,
                        help="local worker processes (default: one per core)")
    parser.add_argument("--run-timeout", type=float, metavar="S",
                        help="local workers: a run not back after S seconds hangs its worker, which is replaced "
                             "(default: 60 s + 10 ms per step)")
    parser.add_argument("--out", default="out/sweep", help="output folder (default out/sweep)")
    parser.add_argument("--ssp", help="the system (default: the project's, built first if needed)")
    parser.add_argument("--step", type=float, help="communication step [s] (default 0.001)")
    parser.add_argument("--stop", type=float, help="stop time [s] (default: the system's)")
    parser.add_argument("--algorithm", default=DEFAULT_ALGORITHM, choices=("jacobi", "gauss-seidel", "iterative"),
                        help=f"coupling of every run (default {DEFAULT_ALGORITHM})")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def config_from(args: argparse.Namespace) -> SweepConfig:
    controllers = [c.strip() for c in (args.controller or "").split(",")] if args.controller else [None]
    if any(not c for c in controllers):
        raise UserError(f"--controller {args.controller!r}: an empty name in the list")
    space = make_space(args.grid, args.sample, args.samples, args.seed)
    command = " ".join(["flexlambda", *(shlex.quote(a) for a in sys.argv[1:])]) if sys.argv[1:2] == ["sweep"] \
        else ""
    return SweepConfig(space=space, controllers=controllers, out=Path(args.out),
                       ssp=Path(args.ssp) if args.ssp else None, scenario=args.scenario, step=args.step,
                       stop=args.stop, algorithm=args.algorithm, scheduler=args.scheduler, workers=args.workers,
                       command=command, run_timeout=args.run_timeout)


def run(args: argparse.Namespace) -> int:
    config = config_from(args)
    outcome = run_sweep(config, progress=not args.no_progress)
    failed = sum(row["status"] != "ok" for row in outcome.rows)
    print(f"flexlambda sweep: {len(outcome.rows)} of {len(outcome.specs)} runs in {outcome.table} "
          f"({outcome.submitted} run now, {outcome.reused} reused, {failed} failed)"
          + (f"; summary {outcome.summary}" if outcome.summary else ""))
    if outcome.lost:
        run_id, reason = outcome.lost[0]
        print(f"flexlambda sweep: {len(outcome.lost)} runs did not come back (first: {run_id}: {reason}); "
              "run the same command again to complete them", file=sys.stderr)
        return 1
    return 0
