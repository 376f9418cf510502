"""The core's own commands as ``flexlambda`` runs them, without the application's command table.

``flexlambda.cli.main`` wires the robot application into ``run`` (its result
profile, its default system); the core's tests run the core's command modules
directly, so they pass with no module of the application imported
(tests/test_packaging.py checks it).
"""
from flexlambda.cli import run_command_module
from flexlambda.cosim.fmu import validate_command
from flexlambda.cosim.master import run_command

CORE_COMMANDS = {"run": run_command, "validate": validate_command}


def main(argv: list[str]) -> int:
    """``main(["run", "--ssp", ...])``: the exit status, a failure as one line on stderr."""
    name, *rest = argv
    return run_command_module(name, CORE_COMMANDS[name], rest)
