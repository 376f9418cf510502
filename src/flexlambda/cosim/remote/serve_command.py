"""``flexlambda serve FILE.fmu --port P``: host an FMU for a remote master.

The FMU runs in this process, through fmpy; the master reaches it as the
component source ``remote://HOST:PORT``. Whatever the FMU does (an error
status, an exception, even a crash of this process) reaches the master as a
ComponentError, never as the master's own end. The first line on stdout is
the address served, so a caller that asked for ``--port 0`` learns the port.
"""
from __future__ import annotations

import argparse
import signal
import sys
from pathlib import Path

from ..errors import UserError
from ..master.component import ComponentError
from .protocol import format_address


def add_server_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--port", type=int, required=True,
                        help="TCP port to listen on (0: any free port, printed on stdout)")
    parser.add_argument("--host", default="127.0.0.1",
                        help="address to listen on (default 127.0.0.1; anything else needs --allow-remote)")
    parser.add_argument("--allow-remote", action="store_true",
                        help="allow listening on a non-loopback address (anyone who reaches it can drive the component)")
    parser.add_argument("--once", action="store_true", help="exit when the first master has freed the component")
    parser.add_argument("--session-timeout", type=float, default=10.0, metavar="S",
                        help="a master silent for S seconds loses its session to the next (default 10)")


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("fmu", type=Path, help="the FMU to serve (FMI 2.0 or 3.0 co-simulation)")
    parser.add_argument("--name", default=None, help="instance name (default: the FMU's file stem)")
    add_server_options(parser)


def start_server(factory, args, **options):
    """Build the ComponentServer for parsed server options; UserError on bad ones."""
    from .server import ComponentServer
    import zmq

    if not 0 <= args.port <= 65535:
        raise UserError(f"--port {args.port} is not a TCP port")
    try:
        return ComponentServer(factory, args.host, args.port, allow_remote=args.allow_remote, once=args.once,
                               session_timeout=args.session_timeout, **options)
    except ValueError as exc:
        raise UserError(str(exc)) from None
    except zmq.ZMQError as exc:
        raise UserError(f"cannot listen on {args.host}:{args.port}: {exc}") from None


def serve(server) -> int:
    """Announce the address, then answer until SIGTERM/SIGINT (or the session ends with --once)."""
    previous = signal.signal(signal.SIGTERM, lambda *_: server.stop())
    print(format_address(server.host, server.port), flush=True)
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        signal.signal(signal.SIGTERM, previous)
    return 0


def run(args: argparse.Namespace) -> int:
    from ..master.fmu_component import LocalFMU

    if not args.fmu.is_file():
        raise UserError(f"{args.fmu}: no such FMU file")
    name = args.name or args.fmu.stem
    try:
        server = start_server(lambda: LocalFMU(name, args.fmu), args, describe_extra={"source": args.fmu.name})
    except ComponentError as exc:
        raise UserError(str(exc)) from None
    print(f"flexlambda serve: {args.fmu} as '{name}'", file=sys.stderr, flush=True)
    return serve(server)
