"""``run``: one co-simulation of an SSP system.

``configure`` and ``run`` are the core's command; an application's own run
command (the robot's: flexlambda/robot/run_command.py) builds on
``add_options`` and ``run_with``, adding its default system, shorthands and
result profile.
"""
from __future__ import annotations

import argparse
import math
import sys
import time

from ..errors import UserError
from ..limits import help_text
from .algorithms import ALGORITHMS, coupling
from .recording import ColumnProfile
from .run import cosimulate

MAX_ITERATIONS = 10_000  # iterative coupling, per step


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--ssp", required=True,
                        help="a directory with SystemStructure.ssd, an .ssd file or an .ssp archive")
    add_options(parser)


def add_options(parser: argparse.ArgumentParser) -> None:
    """Every option of the run but --ssp."""
    parser.epilog = help_text("archive_bytes", "archive_members", "steps", "record_bytes")
    parser.add_argument("--scenario", help="apply scenario_SCENARIO.ssv (or SCENARIO.ssv) from the system's folder/archive")
    parser.add_argument("--step", type=float, default=None, help="communication step [s] (default 0.001)")
    parser.add_argument("--stop", type=float, default=None, help="stop time [s] (default: the SSD's)")
    parser.add_argument("--algorithm", choices=tuple(ALGORITHMS), default="gauss-seidel",
                        help="coupling (default gauss-seidel: a sampled controller stepped before what it drives adds no delay)")
    parser.add_argument("--param", action="append", default=[], metavar="COMPONENT.VARIABLE=VALUE",
                        help="override a start value or parameter (repeatable)")
    parser.add_argument("--replace", action="append", default=[], metavar="COMPONENT=FILE.fmu",
                        help="swap a component for another FMU after a compatibility check (repeatable)")
    parser.add_argument("--multiple", action="append", default=[], metavar="COMPONENT=K",
                        help="step COMPONENT only every K-th communication step, with K*step (repeatable)")
    parser.add_argument("--record", action="append", default=None, metavar="COMPONENT.VARIABLE",
                        help="record these variables instead of every connected output (repeatable)")
    parser.add_argument("--tolerance", type=float, default=1e-10, help="iterative coupling: relative tolerance")
    parser.add_argument("--max-iterations", type=int, default=20, help="iterative coupling: iteration limit")
    parser.add_argument("--realtime", action="store_true", help="pace the steps to the wall clock")
    parser.add_argument("--realtime-overrun", choices=("continue", "stop"), default="continue",
                        help="with --realtime: on a missed deadline count it and go on, or stop")
    parser.add_argument("--safe", action="append", default=[], metavar="[COMPONENT.]INPUT=VALUE",
                        help="safe state commanded after a failure, besides the SSD's (repeatable)")
    parser.add_argument("--isolate", action="append", default=[], metavar="COMPONENT",
                        help="run COMPONENT's FMU in a child process of its own (repeatable; 'all': every FMU), "
                             "so that its crash or hang is a component failure, not the master's end")
    parser.add_argument("--out", default="out/run", help="output directory (default out/run)")


class Progress:
    """``t = 12.3 s of 1000 s (1 %)`` on the terminal, for runs longer than a few seconds of wall time."""

    AFTER = 2.0  # [s] of wall time before the first line

    def __init__(self):
        self.started = time.monotonic()
        self.shown = False

    def __call__(self, t: float, stop: float) -> None:
        if time.monotonic() - self.started < self.AFTER:
            return
        share = f" ({100 * t / stop:.0f} %)" if stop > 0 else ""
        sys.stderr.write(f"\r  t = {t:.6g} s of {stop:g} s{share}   ")
        sys.stderr.flush()
        self.shown = True

    def clear(self) -> None:
        if self.shown:
            sys.stderr.write("\r\033[K")
            sys.stderr.flush()


def realtime_pacer(overrun: str = "continue"):
    """The wall-clock pacer for --realtime."""
    from .realtime import RealTimePacer

    return RealTimePacer(overrun=overrun)


def check_numbers(args: argparse.Namespace) -> None:
    """Every numeric option finite and in range, before anything is loaded (one line otherwise)."""
    for option, value in (("--step", args.step), ("--stop", args.stop)):
        if value is not None and not math.isfinite(value):
            raise UserError(f"{option} {value}: expected a finite number of seconds")
    if args.step is not None and not args.step > 0:
        raise UserError(f"--step {args.step:g}: the communication step must be positive")
    if not (math.isfinite(args.tolerance) and 0 < args.tolerance < 1):
        raise UserError(f"--tolerance {args.tolerance:g}: expected a relative tolerance in (0, 1)")
    if not 1 <= args.max_iterations <= MAX_ITERATIONS:
        raise UserError(f"--max-iterations {args.max_iterations}: expected 1 to {MAX_ITERATIONS}")


def run(args: argparse.Namespace) -> int:
    check_numbers(args)
    return run_with(args)


def run_with(args: argparse.Namespace, *, ssp=None, params=None, profile: ColumnProfile | None = None,
             summary_extra: dict | None = None) -> int:
    """The run the options ask for (checked by ``check_numbers`` first); ``ssp`` and ``params`` instead of
    --ssp and --param when given."""
    algorithm = coupling(args.algorithm, tolerance=args.tolerance, max_iterations=args.max_iterations)
    progress = Progress() if sys.stderr.isatty() else None
    try:
        result = cosimulate(ssp if ssp is not None else args.ssp, scenario=args.scenario,
                            params=args.param if params is None else params, step=args.step, stop=args.stop,
                            algorithm=algorithm, replace=args.replace,
                            multiples=args.multiple, out=args.out, record=args.record, profile=profile,
                            pacer=realtime_pacer(args.realtime_overrun) if args.realtime else None, safe=args.safe,
                            summary_extra=summary_extra, keep=False, progress=progress, isolate=args.isolate)
    finally:
        if progress is not None:
            progress.clear()
    s = result.summary
    rtf = s["real_time_factor"]
    print(f"{s['steps']} steps of {s['step']:g} s to t={s['stop']:g} ({s['algorithm']}) in "
          f"{s['wall_time_s']:.3f} s wall time" + (f", real-time factor {rtf:.1f}" if rtf else "")
          + f"; results in {args.out}")
    return 0
