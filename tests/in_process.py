"""A command line's ``main`` called in the test process, with what a child process would show.

A refusal that comes before anything runs (bad options, bad keys) gives the
same line and exit status here as in a child process, without the start of a
new interpreter for each case; the process itself (``-m``, sys.exit) is shown
by the tests that need a child (signals, crashes, the entry points in
tests/test_cli.py).
"""
import subprocess
import sys

import pytest


def call_main(capsys, main, *args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    """``main(ARGS)`` here (the core's flexlambda.cosim.command_line.main or the application's
    flexlambda.cli.main): exit status, stdout and stderr as a child's."""
    capsys.readouterr()  # only what this command writes
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(sys, "argv", list(sys.argv))  # main() replaces sys.argv[1:] with its arguments
        for name, value in (env or {}).items():
            mp.setenv(name, value)
        try:
            status = main(list(args))
        except SystemExit as exit_:  # argparse's refusals
            status = exit_.code if isinstance(exit_.code, int) else 1
    out, err = capsys.readouterr()
    return subprocess.CompletedProcess([main.__module__, *args], status, out, err)
