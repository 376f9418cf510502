"""One sweep run in a process of its own: ``python -m flexlambda.sweep.child`` (RunSpec JSON on stdin).

Why a process per run: a Python FMU built with pythonfmu 0.7.0 cannot be
instantiated again in a process that has loaded and freed it once (the second
fmi2Instantiate segfaults: the wrapper finds the adapter module of the first
load still imported), and a pythonfmu host process may abort at exit. A fresh
process per run makes every run as independent as ``flexlambda run`` itself,
and a crashing FMU takes only its own run down, not the Dask worker.

The child prints the row as one JSON line on stdout and leaves with
``os._exit`` so that no interpreter shutdown follows the run.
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

    fields = json.loads(sys.stdin.read())
    fields["params"] = tuple((name, float(value)) for name, value in fields["params"])
    row = run_in_this_process(RunSpec(**fields))
    sys.stdout.write(ROW_MARK + json.dumps(row) + "\n")
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0)


if __name__ == "__main__":
    main()
