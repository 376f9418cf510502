"""The ``flexlambda`` command line.

Each sub-command lives in its own module, which provides ``configure(parser)``
and ``run(args) -> int``; the modules are imported only when their command
runs, so ``flexlambda --help`` stays fast.
"""
from __future__ import annotations

import argparse
import importlib
import sys

from .cosim.errors import UserError

# command name -> (module, one-line help)
COMMANDS = {
    "model": ("flexlambda.robot.study.model_info", "key data of the robot model at the start pose"),
    "reference": ("flexlambda.robot.study.reference_command", "the closed loop as one monolithic simulation (no FMUs)"),
    "build": ("flexlambda.robot.fmus.build_command", "build the FMUs and the .ssp archive"),
    "validate": ("flexlambda.cosim.fmu.validate_command", "check FMUs and SSP files"),
    "run": ("flexlambda.cosim.master.run_command", "one co-simulation of an SSP system"),
    "paper": ("flexlambda.robot.study.paper_command", "the paper's study: every scenario x controller, figures and table"),
    "serve": ("flexlambda.cosim.remote.serve_command", "host an FMU in this process for a remote master"),
    "hil-emulator": ("flexlambda.robot.hil.hil_command", "a real-time stand-in for the robot hardware"),
    "sweep": ("flexlambda.robot.sweep.command", "parameter studies on Dask"),
}


def build_parser() -> tuple[argparse.ArgumentParser, dict]:
    parser = argparse.ArgumentParser(prog="flexlambda", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    modules = {}
    wanted = sys.argv[1] if len(sys.argv) > 1 else None
    for name, (module_name, help_text) in COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        # Import only the module of the command being run (and all for --help).
        if wanted in (name, None, "-h", "--help"):
            try:
                module = importlib.import_module(module_name)
            except ModuleNotFoundError as exc:
                if exc.name and exc.name.startswith(module_name.rsplit(".", 1)[0]):
                    continue  # command not available in this build
                raise
            module.configure(p)
            modules[name] = module
    return parser, modules


def main(argv: list[str] | None = None) -> int:
    if argv is not None:
        sys.argv = [sys.argv[0], *argv]
    parser, modules = build_parser()
    args = parser.parse_args(sys.argv[1:])
    if args.command is None:
        parser.print_help()
        return 2
    if args.command not in modules:
        print(f"flexlambda: error: command '{args.command}' is not available yet", file=sys.stderr)
        return 2
    if args.command in ("run", "sweep", "paper"):
        # Application wiring: the generic master learns how to present our own system,
        # and that without --ssp it runs the project's (built into the cache on first use).
        importlib.import_module("flexlambda.robot.study.cosim_profile")
        from .cosim.master.run import set_default_system
        from .robot.project import default_system

        set_default_system(default_system)
    return run_module(args.command, modules[args.command], args)


def run_module(name: str, module, args: argparse.Namespace) -> int:
    """A command module's ``run(args)``: a failure is one line on stderr and the error's exit status."""
    try:
        return int(module.run(args) or 0)
    except UserError as exc:
        print(f"flexlambda {name}: error: {exc}", file=sys.stderr)
        return exc.exit_status
    except KeyboardInterrupt:
        print(f"flexlambda {name}: interrupted", file=sys.stderr)
        return 130


def run_command_module(name: str, module, argv: list[str]) -> int:
    """One command module on ``argv`` as ``flexlambda NAME`` runs it, without the application's wiring
    (what the core's tests run the core's own commands with)."""
    parser = argparse.ArgumentParser(prog=f"flexlambda {name}")
    module.configure(parser)
    return run_module(name, module, parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
