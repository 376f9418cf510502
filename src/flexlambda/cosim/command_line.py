"""A command line of sub-commands: the core's own (``python -m flexlambda.cosim``: run,
validate, serve) and an application's (``flexlambda``, flexlambda/cli.py) run on this one driver.

Each sub-command lives in its own module, which provides ``configure(parser)``
and ``run(args) -> int``; the modules are imported only when their command
runs (or shows its own ``--help``), so ``--help`` imports none of them. Every failure ends with one line on stderr and
a non-zero status.
"""
from __future__ import annotations

import argparse
import importlib
import importlib.util
import sys

from .errors import UserError, write_bug_log

# command name -> (module, one-line help); the modules' names relative to this package
COMMANDS = {
    "run": (".master.run_command", "one co-simulation of an SSP system"),
    "validate": (".fmu.validate_command", "check FMUs and SSP files"),
    "serve": (".remote.serve_command", "host an FMU in this process for a remote master"),
    "keygen": (".remote.keygen_command", "a CURVE key pair for an authenticated server or master"),
}


def build_parser(commands: dict, prog: str, description: str, package: str | None = __package__,
                 ) -> tuple[argparse.ArgumentParser, dict]:
    """The parser of ``commands`` (relative module names resolved in ``package``) and the modules imported."""
    parser = argparse.ArgumentParser(prog=prog, description=description)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    modules = {}
    wanted = sys.argv[1] if len(sys.argv) > 1 else None
    # A command given: its parser alone (its own --help and errors are the same); else all, for the list.
    for name, (module_name, help_text) in ({wanted: commands[wanted]} if wanted in commands else commands).items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        # Only the module of the command being run is imported: the table's help texts list the rest.
        if name == wanted:
            absolute = importlib.util.resolve_name(module_name, package)
            try:
                module = importlib.import_module(absolute)
            except ModuleNotFoundError as exc:
                if exc.name and exc.name.startswith(absolute.rsplit(".", 1)[0]):
                    continue  # command not available in this build
                raise
            module.configure(p)
            modules[name] = module
    return parser, modules


def main(argv: list[str] | None = None, *, commands: dict = COMMANDS, prog: str = "python -m flexlambda.cosim",
         description: str = "The co-simulation core's commands.", package: str | None = __package__) -> int:
    if argv is not None:
        sys.argv = [sys.argv[0], *argv]
    parser, modules = build_parser(commands, prog, description, package)
    args = parser.parse_args(sys.argv[1:])
    if args.command is None:
        parser.print_help()
        return 2
    if args.command not in modules:
        print(f"{prog}: error: command '{args.command}' is not available yet", file=sys.stderr)
        return 2
    try:
        return int(modules[args.command].run(args) or 0)
    except UserError as exc:
        print(f"{prog} {args.command}: error: {exc}", file=sys.stderr)
        return exc.exit_status
    except KeyboardInterrupt:
        print(f"{prog} {args.command}: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # a bug of ours: one line, the traceback in a log file
        log = write_bug_log(exc, f"{prog.split()[-1]}-{args.command}")
        text = " ".join(str(exc).split())
        print(f"{prog} {args.command}: internal error (a bug, please report it): {type(exc).__name__}"
              f"{': ' + text if text else ''}; details in {log}", file=sys.stderr)
        return INTERNAL_ERROR


INTERNAL_ERROR = 70  # EX_SOFTWARE: what a command exits with on a bug of ours
