"""``flexlambda run``: one co-simulation, by default of the project's own system.

The core's run command (cosim/master/run_command.py) with the robot's
defaults: without ``--ssp`` the project's system, ``--controller C`` for
``--param controller.controller=C``, and the robot's result columns and
metrics (study/cosim_profile.py) whenever the system is the robot's. The
FMUs' extractions are kept in the user's cache (``fmus/``) for the next run.
"""
from __future__ import annotations

import argparse

from ..cosim.errors import UserError
from ..cosim.master.fmu_component import EXTRACTIONS
from ..cosim.master.run_command import add_options, check_numbers, run_with
from .cache import cache_dir
from .study.cosim_profile import robot_options

FLAVOURS = ("python", "native", "fmi3")  # the build's folders: OUT/, OUT/native/, OUT/fmi3/


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--ssp", help="a directory with SystemStructure.ssd, an .ssd file or an .ssp archive "
                                      f"(default: the project's system, built into {cache_dir()} on first use)")
    parser.add_argument("--controller", help="shorthand for --param controller.controller=C")
    parser.add_argument("--flavour", choices=FLAVOURS, default="python",
                        help="the project's system with which FMUs: python (pythonfmu, the default), native "
                             "(FMI 2.0 in C) or fmi3 (FMI 3.0 in C); flexlambda build writes all three")
    add_options(parser)


def run(args: argparse.Namespace) -> int:
    check_numbers(args)  # before the project's system may be built
    if args.ssp is not None and args.flavour != "python":
        raise UserError(f"--flavour {args.flavour} picks the project's system: give it without --ssp "
                        f"(or pass --ssp BUILD/{args.flavour}/LambdaRobot.ssp)")
    with EXTRACTIONS.kept_in(cache_dir() / "fmus"):
        return run_with(args, **robot_options(args.ssp, args.controller, args.param, flavour=args.flavour))
