"""flexlambda: co-simulation of a very flexible parallel lambda robot, and its study.

The command line ``flexlambda``: the application's commands on the core's
driver (cosim/command_line.py); each lives in its own module, imported only
when its command runs.
"""
from __future__ import annotations

import atexit
import gc
import os
import sys

from . import blas_environment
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
    "sweep": ("flexlambda.robot.sweep.command", "parameter studies on warm worker processes (or a Dask cluster)"),
}


def main(argv: list[str] | None = None) -> int:
    return command_line.main(argv, commands=COMMANDS, prog="flexlambda", description=__doc__.splitlines()[0],
                             package=None)


# Commands whose process is one run. Loading a run allocates many objects and makes little
# garbage: at Python's default (a collection every 700 new objects) loading the robot's run
# costs about a hundred collections that find almost nothing, at one every 100,000 none,
# and a long run still collects. At its end the process ends at once: the interpreter's
# teardown (every module and object freed one by one, a tenth of a short run's time) does
# nothing a finished run needs; its files are closed, and the atexit handlers still run.
ONE_RUN = {"run"}
ONE_RUN_GC_THRESHOLDS = (100_000, 50, 100)


def console() -> None:
    """The ``flexlambda`` script: ``start_process``, ``main``, ``end_process``."""
    start_process()
    end_process(main())


def _one_run() -> bool:
    return len(sys.argv) > 1 and sys.argv[1] in ONE_RUN


def start_process() -> None:
    """Before the command's imports: one BLAS thread by default; the garbage collector tuned for
    a ONE_RUN command."""
    os.environ.update(blas_environment())
    if _one_run():
        gc.set_threshold(*ONE_RUN_GC_THRESHOLDS)


def end_process(status: int) -> None:
    """End the process with ``status``: at once after the ONE_RUN commands (the atexit handlers
    run, the standard streams are flushed), else the ordinary way."""
    if _one_run():
        atexit._run_exitfuncs()
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(status)
    sys.exit(status)


if __name__ == "__main__":
    console()
