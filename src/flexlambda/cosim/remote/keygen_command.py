"""``flexlambda keygen DIR [--name NAME]``: a CURVE key pair for a server or a master.

Writes ``DIR/NAME.key`` (the public key: give it to the other side) and
``DIR/NAME.key_secret`` (both keys, readable by its owner only) and prints
the public key in hex, as a master puts it in ``remote://HOST:PORT?serverkey=HEX``.
See ``keys`` for who needs which file.
"""
from __future__ import annotations

import argparse
from pathlib import Path

from ..errors import UserError


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("directory", type=Path, help="where to write NAME.key and NAME.key_secret")
    parser.add_argument("--name", default="flexlambda",
                        help="file name of the pair, e.g. server or the master's host (default flexlambda)")


def run(args: argparse.Namespace) -> int:
    from .keys import generate, key_hex, load_public

    try:
        public, secret = generate(args.directory, args.name)
    except ValueError as exc:
        raise UserError(str(exc)) from None
    print(f"public key (hand it out): {public}")
    print(f"secret key (keep it):     {secret}")
    print(f"serverkey={key_hex(load_public(public))}")
    return 0
