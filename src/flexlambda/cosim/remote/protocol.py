"""The wire format between a master and a component served in another process.

The transport is ZeroMQ (a DEALER socket in the master, a ROUTER socket in the
server), so framing, reconnection and buffering are the library's job. A
message is a multipart ZeroMQ message::

    request:  [request_id, body, blob...]
    reply:    [request_id, body, blob...]

``request_id`` is 8 bytes (little-endian unsigned), echoed by the server, so
the master can drop a reply that arrives after it has given up on it.
``body`` is UTF-8 JSON. Floats go through JSON as their shortest repr, which
round-trips every IEEE double exactly (NaN and infinities included), so a
remote component gives bit-identical results. Byte strings (serialized FMU
states) travel as extra frames, referenced in the JSON as ``{"$blob": i}``.

A request body holds a batch of calls executed in order::

    {"calls": [["set_real", [vr...], [value...]], ["do_step", t, h], ...]}

and the reply either ``{"ok": true, "results": [...]}`` (one result per call)
or ``{"ok": false, "index": i, "kind": KIND, "error": "..."}`` for the first
call that failed; the calls after it are not executed. ``KIND`` is one of
``component`` (the component returned an error), ``fault`` (the hardware
reports a fault, e.g. a drive limit), ``busy`` (the server serves another
master) or ``protocol`` (a malformed request).

Both sides bound a message: ``limits.BOUNDS['message_bytes']`` in all (also
ZeroMQ's MAXMSGSIZE on each frame), at most ``MAX_BLOBS`` binary frames, and
what a server checks in a request before it acts on it is ``validation``'s.
The link may be authenticated and encrypted with CURVE keys (``keys``).
"""
from __future__ import annotations

import ipaddress
import json
import socket
import struct
from dataclasses import asdict
from typing import Any
from urllib.parse import urlsplit

from ..limits import limit
from ..master.component import Capabilities, Variable

SCHEME = "remote"
PROTOCOL_VERSION = 1

# The calls a server answers, with the Component method each one maps to.
CALLS = (
    "describe", "instantiate", "setup_experiment", "enter_initialization_mode",
    "exit_initialization_mode", "do_step", "terminate", "free",
    "get_real", "set_real", "get_integer", "set_integer",
    "get_boolean", "set_boolean", "get_string", "set_string",
    "get_state", "set_state", "free_state", "serialize_state", "deserialize_state",
)
# Calls whose only effect is on the component: the client may send them
# together with the next call that needs an answer.
DEFERRABLE = frozenset({"set_real", "set_integer", "set_boolean", "set_string"})

_ID = struct.Struct("<Q")
MAX_BLOBS = 16  # binary frames in one message (a request carries at most one state)


class ProtocolError(ValueError):
    """A message that does not follow this protocol."""


# -- addresses -------------------------------------------------------------
def is_remote_source(source: str) -> bool:
    return isinstance(source, str) and source.startswith(SCHEME + "://")


def parse_address(source: str) -> tuple[str, int]:
    """``remote://HOST:PORT`` -> (host, port)."""
    parts = urlsplit(source)
    try:
        port = parts.port
    except ValueError:  # not a number, or beyond 65535
        port = None
    if parts.scheme != SCHEME or not parts.hostname or port is None or not 1 <= port <= 65535:
        raise ValueError(f"'{source}' is not a remote component address (expected remote://HOST:PORT, "
                         "PORT in 1-65535)")
    return parts.hostname, port


def format_address(host: str, port: int) -> str:
    return f"{SCHEME}://{host}:{port}"


def tcp_endpoint(host: str, port: int) -> str:
    if ":" in host:  # IPv6 literal
        return f"tcp://[{host}]:{port}"
    return f"tcp://{host}:{port}"


def is_loopback(host: str) -> bool:
    """Whether every address ``host`` resolves to is a loopback address."""
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        pass
    try:
        infos = socket.getaddrinfo(host, None)
    except socket.gaierror:
        return False
    return bool(infos) and all(ipaddress.ip_address(info[4][0]).is_loopback for info in infos)


def check_bind_host(host: str, allow_remote: bool, authenticated: bool = False) -> None:
    """Refuse to listen beyond this machine unless asked to explicitly, and then only with CURVE keys."""
    if is_loopback(host):
        return
    if not allow_remote:
        raise ValueError(
            f"refusing to listen on '{host}': it is not a loopback address; "
            "anyone who reaches it could drive the component (--allow-remote with CURVE keys opens it "
            "to the masters you allow)")
    if not authenticated:
        raise ValueError("--allow-remote needs CURVE keys: --secret-key SERVER.key_secret and "
                         "--allow-client MASTER.key (or a directory of them); make them with flexlambda keygen DIR")


# -- messages --------------------------------------------------------------
class Blob:
    """Bytes to send as a frame of their own (only FMU states are bytes)."""

    __slots__ = ("data",)

    def __init__(self, data: bytes):
        self.data = bytes(data)


def _encode_blobs(items: list, blobs: list[bytes]) -> list:
    out = []
    for item in items:
        if isinstance(item, Blob):
            blobs.append(item.data)
            item = {"$blob": len(blobs) - 1}
        elif isinstance(item, list):
            item = _encode_blobs(item, blobs)
        out.append(item)
    return out


# Deepest nesting of lists in ``calls``/``results`` that can hold a binary frame reference
# (calls > call > argument); a blob is never deeper.
_BLOB_DEPTH = 3


def _decode_blobs(value: Any, blobs: list[bytes], depth: int = 0) -> Any:
    if isinstance(value, dict) and "$blob" in value:
        index = value["$blob"]
        if not isinstance(index, int) or isinstance(index, bool) or not 0 <= index < len(blobs):
            raise ProtocolError("a message references a missing binary frame")
        return blobs[index]
    if isinstance(value, list) and depth < _BLOB_DEPTH:
        return [_decode_blobs(v, blobs, depth + 1) for v in value]
    return value


def encode(request_id: int, body: dict, has_blobs: bool = False) -> list[bytes]:
    """The frames of a message; ``has_blobs`` when Blob values are inside ``calls``/``results``."""
    blobs: list[bytes] = []
    if has_blobs:
        body = {key: _encode_blobs(value, blobs) if key in ("calls", "results") else value
                for key, value in body.items()}
    return [_ID.pack(request_id), json.dumps(body, separators=(",", ":")).encode(), *blobs]


def message_size(frames: list[bytes]) -> int:
    return sum(len(frame) for frame in frames)


def decode(frames: list[bytes]) -> tuple[int, dict]:
    """(request id, body) of a message; ProtocolError, never anything else, for one that is not."""
    if len(frames) < 2 or len(frames[0]) != _ID.size:
        raise ProtocolError("a message needs a request id and a body")
    if len(frames) > 2 + MAX_BLOBS:
        raise ProtocolError(f"a message has {len(frames)} frames, more than {2 + MAX_BLOBS}")
    size = message_size(frames)
    if size > limit("message_bytes"):
        raise ProtocolError(f"a message of {size} bytes is larger than the limit of {limit('message_bytes')}")
    (request_id,) = _ID.unpack(frames[0])
    try:
        body = json.loads(frames[1])
    except (ValueError, UnicodeDecodeError) as exc:
        raise ProtocolError(f"the body is not JSON: {str(exc)[:80]}") from None
    except RecursionError:
        raise ProtocolError("the body is nested too deeply") from None
    if not isinstance(body, dict):
        raise ProtocolError("the body is not a JSON object")
    if len(frames) > 2:  # only then can a value stand for a binary frame
        blobs = list(frames[2:])
        for key in ("calls", "results"):
            if key in body:
                body[key] = _decode_blobs(body[key], blobs)
    return request_id, body


# -- describe ----------------------------------------------------------------
def describe_payload(variables: dict[str, Variable], capabilities: Capabilities, **extra: Any) -> dict:
    """What the master needs to build the component without the FMU file."""
    return {
        "protocol": PROTOCOL_VERSION,
        "variables": [asdict(v) for v in variables.values()],
        "capabilities": asdict(capabilities),
        **extra,
    }


def parse_describe(payload: dict) -> tuple[dict[str, Variable], Capabilities, dict]:
    if payload.get("protocol") != PROTOCOL_VERSION:
        raise ProtocolError(f"the server speaks protocol {payload.get('protocol')}, this master {PROTOCOL_VERSION}")
    variables = {v["name"]: Variable(**v) for v in payload["variables"]}
    capabilities = Capabilities(**payload["capabilities"])
    extra = {k: v for k, v in payload.items() if k not in ("protocol", "variables", "capabilities")}
    return variables, capabilities, extra
