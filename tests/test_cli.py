"""The command line imports only what the command that runs uses."""
import json
import os
import subprocess
import sys

import pytest

from flexlambda.cli import COMMANDS

# What a command line that imported "everything" would drag in; none of it is needed to list the commands.
HEAVY = ("numpy", "scipy", "fmpy", "pythonfmu", "lxml", "zmq", "dask", "matplotlib")

IMPORTED = """
import json, sys
from flexlambda.cli import main
try:
    main(sys.argv[1:])
except SystemExit:
    pass
print(json.dumps(sorted(sys.modules)), file=sys.stderr)
"""


def _modules_after(code: str, *args: str) -> set[str]:
    done = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    return set(json.loads(done.stderr.strip().splitlines()[-1]))


def imported_by(*args: str) -> set[str]:
    """The modules a fresh interpreter holds after ``flexlambda ARGS`` (which must exit by --help)."""
    return _modules_after(IMPORTED, *args)


def imported_with(module: str) -> set[str]:
    """The modules a fresh interpreter holds after importing ``module`` alone."""
    return _modules_after(f"import json, sys, {module}\nprint(json.dumps(sorted(sys.modules)), file=sys.stderr)")


def _top(modules: set[str]) -> set[str]:
    return {name.split(".")[0] for name in modules}


def test_help_lists_every_command_without_importing_one():
    modules = imported_by("--help")
    assert not _top(modules) & set(HEAVY)
    assert {m for m in modules if m.startswith("flexlambda")} <= {"flexlambda", "flexlambda.cli", "flexlambda.cosim",
                                                                 "flexlambda.cosim.command_line",
                                                                 "flexlambda.cosim.errors"}
    done = subprocess.run([sys.executable, "-m", "flexlambda.cli", "--help"], capture_output=True, text=True,
                          timeout=60)
    assert done.returncode == 0
    for name, (_, help_text) in COMMANDS.items():
        assert name in done.stdout and help_text.split()[0] in done.stdout


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_a_command_imports_its_own_module_and_no_other_commands(command):
    modules = imported_by(command, "--help")
    own = COMMANDS[command][0]
    assert own in modules
    # another command's module only when the command's own module uses it (hil-emulator serves as serve does);
    # what the own module imports alone takes a second interpreter, started only when there is one to excuse
    others = modules & {module for name, (module, _) in COMMANDS.items() if name != command}
    if others:
        others -= imported_with(own)
    assert not others, f"flexlambda {command} imports {sorted(others)}"


def test_every_command_starts_with_one_blas_thread_unless_the_user_chose(monkeypatch):
    from flexlambda import BLAS_THREADS, cli

    monkeypatch.setattr(sys, "argv", ["flexlambda", "paper"])
    for variable in BLAS_THREADS:
        monkeypatch.delenv(variable, raising=False)
    monkeypatch.setenv("MKL_NUM_THREADS", "4")
    cli.start_process()
    assert os.environ["OPENBLAS_NUM_THREADS"] == "1" and os.environ["OMP_NUM_THREADS"] == "1"
    assert os.environ["MKL_NUM_THREADS"] == "4"


def test_importing_the_package_sets_one_blas_thread_unless_the_user_chose():
    code = ("import os, flexlambda; print(os.environ['OPENBLAS_NUM_THREADS'], os.environ['MKL_NUM_THREADS'], "
            "os.environ['OMP_NUM_THREADS'])")
    env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
                                                             "OMP_NUM_THREADS")}
    out = subprocess.run([sys.executable, "-c", code], env={**env, "MKL_NUM_THREADS": "3"}, capture_output=True,
                         text=True, check=True).stdout.split()
    assert out == ["1", "3", "1"]
