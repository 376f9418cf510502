"""flexlambda: co-simulation of a very flexible parallel lambda robot, and its study.

The command line ``flexlambda``: the application's commands on the core's
driver (cosim/command_line.py); each lives in its own module, imported only
when its command runs.
"""
from __future__ import annotations

import sys

from .cosim import command_line

# command name -> (module, one-line help)
COMMANDS = {
    "model": ("flexlambda.robot.study.model_info", "key data of the robot model at the start pose"),
    "reference": ("flexlambda.robot.study.reference_command", "the closed loop as one monolithic simulation (no FMUs)"),
    "build": ("flexlambda.robot.fmus.build_command", "build the FMUs and the .ssp archive"),
    "validate": ("flexlambda.cosim.fmu.validate_command", "check FMUs and SSP files"),
    "run": ("flexlambda.robot.run_command", "one co-simulation of an SSP system"),
    "bound": ("flexlambda.robot.study.bound_command", "the physical limit: the least peak EE error for the EE force step"),
    "paper": ("flexlambda.robot.study.paper_command", "the paper's study: every scenario x controller, figures and table"),
    "serve": ("flexlambda.cosim.remote.serve_command", "host an FMU in this process for a remote master"),
    "hil-emulator": ("flexlambda.robot.hil.hil_command", "a real-time stand-in for the robot hardware"),
    "keygen": ("flexlambda.cosim.remote.keygen_command", "a CURVE key pair for an authenticated server or master"),
    "sweep": ("flexlambda.robot.sweep.command", "parameter studies on Dask"),
}


def main(argv: list[str] | None = None) -> int:
    return command_line.main(argv, commands=COMMANDS, prog="flexlambda", description=__doc__.splitlines()[0],
                             package=None)


if __name__ == "__main__":
    sys.exit(main())
