"""One sweep run in a process of its own: ``python -m flexlambda.robot.sweep.child`` (RunSpec JSON on stdin).

Why a process per run: it makes every run as independent as ``flexlambda
run`` itself: a crashing FMU (native code, a segfault) takes only its own run
down, not the Dask worker, and whatever an FMU leaves behind in the
interpreter (pythonfmu's FMUs share one per process) goes with the run.

The child prints the row as one JSON line on stdout and exits normally (the
master frees its FMUs so that the interpreter's shutdown is safe: see
flexlambda/cosim/pythonfmu_compat/wrapper_guard.py, point 4).
"""
from __future__ import annotations

import json
import os
import signal
import sys

PARENT_ENV = "FLEXLAMBDA_SWEEP_PARENT"
ROW_MARK = "FLEXLAMBDA-SWEEP-ROW "


def _die_with_parent() -> None:
    """Linux: be killed when the worker that started this run dies (e.g. killed mid-run)."""
    try:
        import ctypes
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        return
    expected = os.environ.get(PARENT_ENV)
    if expected and os.getppid() != int(expected):  # the parent died before prctl took effect
        os._exit(1)


def main() -> None:
    _die_with_parent()
    from .runs import RunSpec, run_in_this_process

    from ...cosim.master.system import Interrupted
    from .runs import INTERRUPTED_STATUS

    fields = json.loads(sys.stdin.read())
    fields["params"] = tuple((name, float(value)) for name, value in fields["params"])
    try:
        row = run_in_this_process(RunSpec(**fields))
    except (Interrupted, KeyboardInterrupt):  # Ctrl-C in the run or around it: no row
        sys.exit(INTERRUPTED_STATUS)
    sys.stdout.write(ROW_MARK + json.dumps(row) + "\n")
    sys.stdout.flush()


if __name__ == "__main__":
    main()
