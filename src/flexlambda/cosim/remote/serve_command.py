"""``flexlambda serve FILE.fmu --port P``: host an FMU for a remote master.

The FMU runs in this process, through fmpy; the master reaches it as the
component source ``remote://HOST:PORT``. Whatever the FMU does (an error
status, an exception, even a crash of this process) reaches the master as a
ComponentError, never as the master's own end. The first line on stdout is
the address served, so a caller that asked for ``--port 0`` learns the port.
"""
from __future__ import annotations

import argparse
import math
import signal
import sys
from pathlib import Path

from ..errors import UserError
from ..limits import help_text
from ..master.component import ComponentError
from .protocol import format_address


def add_server_options(parser: argparse.ArgumentParser) -> None:
    parser.epilog = help_text("message_bytes", "message_values", "states")
    parser.add_argument("--port", type=int, required=True,
                        help="TCP port to listen on (0: any free port, printed on stdout)")
    parser.add_argument("--host", default="127.0.0.1",
                        help="address to listen on (default 127.0.0.1; anything else needs --allow-remote)")
    parser.add_argument("--allow-remote", action="store_true",
                        help="allow listening on a non-loopback address; needs --secret-key and --allow-client")
    parser.add_argument("--secret-key", type=Path, default=None, metavar="FILE.key_secret",
                        help="this server's CURVE key pair (flexlambda keygen): authenticate masters, encrypt the link")
    parser.add_argument("--allow-client", action="append", type=Path, default=[], metavar="FILE.key|DIR",
                        help="the public key of a master allowed in (a .key file or a directory of them; repeatable)")
    parser.add_argument("--once", action="store_true", help="exit when the first master has freed the component")
    parser.add_argument("--session-timeout", type=float, default=10.0, metavar="S",
                        help="a master silent for S seconds loses its session to the next (default 10)")


def server_keys(args):
    """The CURVE keys the options name (None without --secret-key); UserError for bad ones."""
    from .keys import ServerKeys, available

    if args.secret_key is None:
        if args.allow_client:
            raise UserError("--allow-client needs --secret-key (the server's own key pair)")
        return None
    if not args.allow_client:
        raise UserError("--secret-key needs --allow-client: the public keys of the masters allowed in")
    if not available():
        raise UserError("this ZeroMQ has no CURVE support (libzmq built without libsodium)")
    try:
        return ServerKeys.load(args.secret_key, args.allow_client)
    except ValueError as exc:
        raise UserError(str(exc)) from None


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("fmu", type=Path, help="the FMU to serve (FMI 2.0 or 3.0 co-simulation)")
    parser.add_argument("--name", default=None, help="instance name (default: the FMU's file stem)")
    add_server_options(parser)


def check_seconds(option: str, value: float, *, most: float = 86400.0, zero: bool = False) -> float:
    """A duration option: finite, positive (or 0 when ``zero`` means off), at most ``most``."""
    if not math.isfinite(value) or value < 0 or (value == 0 and not zero) or value > most:
        raise UserError(f"{option} {value:g}: expected a number of seconds in "
                        f"{'[0' if zero else '(0'}, {most:g}]")
    return value


def start_server(factory, args, **options):
    """Build the ComponentServer for parsed server options; UserError on bad ones."""
    from .server import ComponentServer
    import zmq

    if not 0 <= args.port <= 65535:
        raise UserError(f"--port {args.port} is not a TCP port")
    check_seconds("--session-timeout", args.session_timeout)
    keys = server_keys(args)
    try:
        return ComponentServer(factory, args.host, args.port, allow_remote=args.allow_remote, once=args.once,
                               session_timeout=args.session_timeout, keys=keys, **options)
    except ValueError as exc:
        raise UserError(str(exc)) from None
    except zmq.ZMQError as exc:
        raise UserError(f"cannot listen on {args.host}:{args.port}: {exc}") from None


def serve(server) -> int:
    """Announce the address, then answer until SIGTERM/SIGINT (or the session ends with --once)."""
    previous = signal.signal(signal.SIGTERM, lambda *_: server.stop())
    address = format_address(server.host, server.port)
    if server.public_key is not None:  # what a master puts in its address to know it is this server
        from .keys import key_hex

        address += f"?serverkey={key_hex(server.public_key)}"
    print(address, flush=True)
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
