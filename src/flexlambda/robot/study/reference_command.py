"""``flexlambda reference``: the closed loop as one monolithic simulation (no FMUs)."""
from __future__ import annotations

import argparse
from pathlib import Path

from ..control.controllers import KINDS
from .reference import run_reference
from ...cosim.master.output import as_table, write_results
from .system import SCENARIOS, component_parameters


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenario", required=True, help=f"one of {', '.join(SCENARIOS)}")
    parser.add_argument("--controller", required=True, help=f"one of {', '.join(KINDS)}")
    parser.add_argument("--step", type=float, default=1e-3, help="recording (communication) step [s]")
    parser.add_argument("--stop", type=float, default=0.9, help="stop time [s]")
    parser.add_argument("--param", action="append", default=[], metavar="COMPONENT.VARIABLE=VALUE",
                        help="override a parameter (repeatable)")
    parser.add_argument("--drive-delay", type=float, default=0.0, metavar="S",
                        help="the drives apply each command S later (whole samples), as drives behind a link do")
    parser.add_argument("--out", type=Path, default=Path("out/reference"), help="output folder")


def run(args) -> int:
    params = component_parameters(args.scenario, args.controller, args.param)
    result = run_reference(params, step=args.step, stop=args.stop, scenario=args.scenario, drive_delay=args.drive_delay)
    write_results(args.out, *as_table(result.columns), result.summary)
    s = result.summary
    print(f"{args.scenario} / {s['controller']}: e_abs max {s['e_abs_max'] * 1e3:.4f} mm, "
          f"rms {s['e_abs_rms'] * 1e3:.4f} mm, residual strain {s['strain_residual']:.3g}, "
          f"wall {s['wall_time_s']:.2f} s -> {args.out}")
    return 0
