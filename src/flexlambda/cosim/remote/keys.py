"""ZeroMQ CURVE keys: who may drive a served component, and that nobody reads or alters the link.

A server that listens beyond this machine authenticates every master by its
public key and encrypts the link (CURVE, ZeroMQ's elliptic-curve security).
Keys are ZeroMQ certificate files as ``zmq.auth`` writes them:
``NAME.key`` holds the public key only (hand it out), ``NAME.key_secret``
both keys (keep it to yourself; written readable by its owner only).

- the server takes its own ``.key_secret`` and the allowed masters' public
  ``.key`` files (or directories of them);
- a master takes the server's public key, in its ``remote://`` address as
  ``?serverkey=HEX`` (64 hex digits, what ``flexlambda keygen`` prints; a Z85
  key percent-encoded works too) or ``?serverkey_file=PATH``, and its own
  ``.key_secret`` as ``?clientkey=PATH`` or in ``FLEXLAMBDA_CLIENT_KEY``.

Every problem is a ``ValueError`` with one line naming the file or the value.
"""
from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path

import zmq
import zmq.utils.z85

CLIENT_KEY_ENV = "FLEXLAMBDA_CLIENT_KEY"
_HEX = re.compile(r"[0-9a-fA-F]{64}")


def available() -> bool:
    return bool(zmq.has("curve"))


def generate(directory: str | Path, name: str) -> tuple[Path, Path]:
    """Write NAME.key and NAME.key_secret into ``directory``; refuse to overwrite a key."""
    if not available():
        raise ValueError("this ZeroMQ has no CURVE support (libzmq built without libsodium)")
    if not re.fullmatch(r"[A-Za-z0-9_.-]+", name) or name.startswith("."):
        raise ValueError(f"key name {name!r}: use letters, digits, '.', '_' and '-' only")
    directory = Path(directory)
    public, secret = directory / f"{name}.key", directory / f"{name}.key_secret"
    for path in (public, secret):
        if path.exists():
            raise ValueError(f"{path} exists already; remove it or pick another name")
    try:
        directory.mkdir(parents=True, exist_ok=True)
        import zmq.auth  # here: it brings asyncio, which a master without keys need not load

        previous = os.umask(0o077)  # the secret file is born private
        try:
            zmq.auth.create_certificates(str(directory), name)
        finally:
            os.umask(previous)
        public.chmod(0o644)
    except OSError as exc:
        raise ValueError(f"cannot write keys into {directory}: {exc.strerror or exc}") from None
    return public, secret


def _load(path: str | Path) -> tuple[bytes, bytes | None]:
    import zmq.auth

    path = Path(path)
    if path.is_dir():
        raise ValueError(f"{path}: a directory, not a key file")
    if not path.is_file():
        raise ValueError(f"{path}: no such key file")
    try:
        public, secret = zmq.auth.load_certificate(str(path))
    except (ValueError, OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: not a ZeroMQ certificate file ({exc})") from None
    if public is None or len(public) != 40:
        raise ValueError(f"{path}: not a ZeroMQ certificate file (no public key)")
    return public, secret


def load_key_pair(path: str | Path) -> tuple[bytes, bytes]:
    """(public, secret) Z85 keys of a ``.key_secret`` file."""
    public, secret = _load(path)
    if secret is None or len(secret) != 40:
        raise ValueError(f"{path}: holds no secret key (give the .key_secret file, not the .key)")
    return public, secret


def load_public(path: str | Path) -> bytes:
    return _load(path)[0]


def load_allowed(paths) -> frozenset[bytes]:
    """The public keys in the given ``.key`` files and directories of them."""
    keys = set()
    for path in paths:
        path = Path(path)
        if path.is_dir():
            files = sorted(path.glob("*.key"))
            if not files:
                raise ValueError(f"{path}: no .key files (public keys of the masters to allow) in it")
            keys.update(load_public(file) for file in files)
        else:
            keys.add(load_public(path))
    return frozenset(keys)


def parse_server_key(text: str) -> bytes:
    """A server's public key from an address: 64 hex digits or 40 Z85 characters."""
    text = text.strip()
    if _HEX.fullmatch(text):
        return zmq.utils.z85.encode(bytes.fromhex(text))
    if len(text) == 40:
        try:
            zmq.utils.z85.decode(text.encode())
            return text.encode()
        except (ValueError, KeyError, TypeError):
            pass
    raise ValueError("serverkey: expected the server's public key as 64 hex digits (flexlambda keygen prints it)")


def key_hex(public: bytes) -> str:
    return zmq.utils.z85.decode(public).hex()


@dataclass(frozen=True)
class ServerKeys:
    """What a CURVE server needs: its own key pair and the masters it lets in."""

    public: bytes
    secret: bytes
    allowed: frozenset[bytes]

    @classmethod
    def load(cls, secret_file: str | Path, allowed_paths) -> "ServerKeys":
        public, secret = load_key_pair(secret_file)
        allowed = load_allowed(allowed_paths)
        if not allowed:
            raise ValueError("no master is allowed: give the public keys of the masters (--allow-client)")
        return cls(public, secret, allowed)


@dataclass(frozen=True)
class ClientKeys:
    """What a CURVE master needs: the server's public key and its own key pair."""

    server: bytes
    public: bytes
    secret: bytes
