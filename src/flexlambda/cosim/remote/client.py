"""A component served by another process, reached at ``remote://HOST:PORT``.

``RemoteComponent`` is the master's side of the remote protocol
(``protocol``): every Component call becomes a request that must be
answered within a timeout. The link itself is watched through ZeroMQ's
socket monitor, so a server that dies (its process killed, a segfault in the
FMU it hosts) ends the waiting call at once instead of after the timeout.

Two things keep a step at one round trip, without changing what the master
observes:

- set_* calls only change the component, so they are held back and sent in
  the same message as the next call that needs an answer (an error in one of
  them is raised by that call);
- the outputs read right after a do_step are asked for in the do_step's own
  message the next time round, and served from that answer as long as
  nothing but reads has happened since.

The address may carry options, ``remote://HOST:PORT?timeout=S&step_timeout=S``
and the CURVE keys of an authenticated server (``address_options``, ``keys``);
a server that refuses this master's key, or wants keys it was not given,
fails the first call at once with the reason.

Any failure of the link (a timeout, the connection lost, nothing listening)
raises ``LinkError`` and leaves the component unreachable: later calls fail at
once, and ``safe_stop`` skips it. A fault the hardware reports raises
``RemoteFault``; that component is still reachable.
"""
from __future__ import annotations

import itertools
import math
import os
import time
import weakref
from urllib.parse import parse_qs, urlsplit
from typing import Any, Sequence

import zmq
from zmq.utils.monitor import recv_monitor_message

from ..limits import limit
from ..master.component import Component, ComponentError
from . import keys as curve
from .keys import ClientKeys
from .protocol import (Blob, ProtocolError, decode, encode, format_address, parse_address,
                              parse_describe, tcp_endpoint)

DEFAULT_TIMEOUT = 5.0
_MAX_PREFETCH = 4

MAX_TIMEOUT = 3600.0  # s; a longer wait is a typo, not a plan
_OPTIONS = ("timeout", "step_timeout", "serverkey", "serverkey_file", "clientkey")

_HANDSHAKE_FAILED = (zmq.EVENT_HANDSHAKE_FAILED_NO_DETAIL | zmq.EVENT_HANDSHAKE_FAILED_PROTOCOL
                     | zmq.EVENT_HANDSHAKE_FAILED_AUTH)
_MONITORED = zmq.EVENT_CONNECTED | zmq.EVENT_DISCONNECTED | zmq.EVENT_CONNECT_RETRIED | _HANDSHAKE_FAILED


class LinkError(ComponentError):
    """The link to a remote component failed; it can no longer be reached."""


class RemoteFault(ComponentError):
    """The remote hardware reports a fault (e.g. a drive limit); it is still reachable."""


class RemoteState:
    """An FMU state kept by the server, known here by its handle."""

    __slots__ = ("handle",)

    def __init__(self, handle: int):
        self.handle = handle

    def __repr__(self) -> str:
        return f"RemoteState({self.handle})"


def _close(socket: zmq.Socket, monitor: zmq.Socket, context: zmq.Context) -> None:
    if not socket.closed:
        try:
            socket.disable_monitor()
        except zmq.ZMQError:
            pass
    monitor.close(linger=0)
    socket.close(linger=0)
    context.term()


class RemoteComponent(Component):
    """A Component whose calls are answered by ``flexlambda serve`` or ``hil-emulator``."""

    def __init__(self, name: str, address: str, *, timeout: float | None = None,
                 step_timeout: float | None = None, keys: ClientKeys | None = None):
        try:
            host, port = parse_address(address)
            options = address_options(address)
        except ValueError as exc:
            raise ComponentError(f"{name}: {exc}") from None
        self.name = name
        self.address = format_address(host, port)
        timeout = options.get("timeout", DEFAULT_TIMEOUT) if timeout is None else timeout
        step_timeout = options.get("step_timeout", timeout) if step_timeout is None else step_timeout
        for what, value in (("timeout", timeout), ("step_timeout", step_timeout)):
            if not (isinstance(value, (int, float)) and 0 < value <= MAX_TIMEOUT):  # NaN fails too
                raise ComponentError(f"{name}: {what}={value!r} in {address}: expected seconds in (0, {MAX_TIMEOUT:g}]")
        self.timeout = timeout
        self.step_timeout = step_timeout
        keys = options.get("keys") if keys is None else keys
        self.authenticated = keys is not None
        self.reachable = True
        self._broken: str | None = None
        self._connected = False
        self._ids = itertools.count(1)
        self._pending: list[list] = []
        self._prefetch: list[tuple[int, ...]] = []  # the vrs read after the last do_step
        self._cache: dict[tuple[int, ...], list[float]] = {}
        self._after_step = False

        self._context = zmq.Context()
        self._socket = self._context.socket(zmq.DEALER)
        self._socket.setsockopt(zmq.LINGER, 0)
        self._socket.setsockopt(zmq.MAXMSGSIZE, limit("message_bytes"))
        if keys is not None:
            self._socket.curve_serverkey = keys.server
            self._socket.curve_publickey = keys.public
            self._socket.curve_secretkey = keys.secret
        self._monitor = self._socket.get_monitor_socket(_MONITORED)
        self._finalizer = weakref.finalize(self, _close, self._socket, self._monitor, self._context)
        self._socket.connect(tcp_endpoint(host, port))
        self._poller = zmq.Poller()
        self._poller.register(self._socket, zmq.POLLIN)
        self._poller.register(self._monitor, zmq.POLLIN)

        payload = self._request([["describe"]])[0]
        try:
            self.variables, self.capabilities, self.info = parse_describe(payload)
        except (ProtocolError, KeyError, TypeError) as exc:
            self._fail(f"{self.address} does not describe a component: {exc}")

    @classmethod
    def from_source(cls, name: str, source: str, **options: Any) -> "RemoteComponent":
        return cls(name, source, **options)

    def close(self) -> None:
        """Drop the link without telling the server (it frees a silent session itself)."""
        self._finalizer()

    # -- the link ------------------------------------------------------------
    def _fail(self, reason: str) -> None:
        self.reachable = False
        self._broken = reason
        self.close()
        raise LinkError(f"{self.name}: {reason}")

    def _watch_link(self) -> None:
        """Read the pending link events; fail on a lost or refused connection."""
        while self._monitor.poll(0):
            event = recv_monitor_message(self._monitor)["event"]
            if event == zmq.EVENT_CONNECTED:
                self._connected = True
            elif event == zmq.EVENT_DISCONNECTED:
                self._fail(f"connection to {self.address} lost (the server closed it or died)")
            elif event == zmq.EVENT_CONNECT_RETRIED and not self._connected:
                self._fail(f"nothing answers at {self.address} (is the server running?)")
            elif event == zmq.EVENT_HANDSHAKE_FAILED_AUTH:
                self._fail(f"{self.address} refused this master's key (not among the server's allowed clients)")
            elif event & _HANDSHAKE_FAILED:
                self._fail(f"the security handshake with {self.address} failed: "
                           + ("is serverkey the server's public key?" if self.authenticated else
                              "the server wants CURVE keys (serverkey=... in the address, and this master's "
                              "key pair)"))

    def _request(self, calls: list[list], timeout: float | None = None, has_blobs: bool = False) -> list:
        if self._broken is not None:
            raise LinkError(f"{self.name}: no longer reachable ({self._broken})")
        self._watch_link()
        request_id = next(self._ids)
        self._socket.send_multipart(encode(request_id, {"calls": calls}, has_blobs))
        limit = self.timeout if timeout is None else timeout
        deadline = time.monotonic() + limit
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                what = calls[-1][0]
                self._fail(f"no answer from {self.address} to {what} within {limit:g} s")
            events = dict(self._poller.poll(math.ceil(remaining * 1e3)))
            if self._monitor in events:
                self._watch_link()
            if self._socket in events:
                try:
                    reply_id, body = decode(self._socket.recv_multipart())
                except ProtocolError as exc:
                    self._fail(f"{self.address} sent a malformed reply: {exc}")
                if reply_id != request_id:
                    continue  # the late answer to a call given up on
                if body.get("ok"):
                    return body["results"]
                self._raise_reply_error(calls, body)

    def _raise_reply_error(self, calls: list[list], body: dict) -> None:
        index = body.get("index", len(calls) - 1)
        text = f"{self.name}: {body.get('error', 'the remote call failed')}"
        kind = body.get("kind")
        if kind == "fault":
            raise RemoteFault(text)
        if kind in ("busy", "protocol"):
            self._fail(f"{self.address}: {body.get('error', kind)}")
        error = ComponentError(text)
        error.failed_call = calls[index][0] if 0 <= index < len(calls) else None
        error.results = body.get("results")
        raise error

    def _call(self, op: str, *args: Any, timeout: float | None = None) -> Any:
        """One call that needs an answer, sent with the held-back set_* calls."""
        calls, self._pending = [*self._pending, [op, *args]], []
        self._cache.clear()
        self._after_step = False
        return self._request(calls, timeout, has_blobs=op == "deserialize_state")[-1]

    def _defer(self, op: str, vrs: Sequence[int], values: Sequence[Any]) -> None:
        if self._broken is not None:
            raise LinkError(f"{self.name}: no longer reachable ({self._broken})")
        if len(vrs) != len(values):
            raise ComponentError(f"{self.name}: {op} got {len(vrs)} references and {len(values)} values")
        self._pending.append([op, list(vrs), list(values)])
        self._cache.clear()
        self._after_step = False

    def flush(self) -> None:
        """Send the held-back set_* calls now (e.g. a safe command that must arrive)."""
        if self._pending:
            calls, self._pending = self._pending, []
            self._cache.clear()
            self._request(calls)

    # -- life cycle ----------------------------------------------------------
    def instantiate(self) -> None:
        self._call("instantiate")

    def setup_experiment(self, start_time: float, stop_time: float | None = None,
                         tolerance: float | None = None) -> None:
        self._call("setup_experiment", start_time, stop_time, tolerance)

    def enter_initialization_mode(self) -> None:
        self._call("enter_initialization_mode")

    def exit_initialization_mode(self) -> None:
        self._call("exit_initialization_mode")

    def do_step(self, current_time: float, step_size: float) -> None:
        calls = [*self._pending, ["do_step", current_time, step_size]]
        n_sets = len(self._pending)
        self._pending = []
        calls += [["get_real", list(vrs)] for vrs in self._prefetch]
        self._cache.clear()
        try:
            results = self._request(calls, self.step_timeout + max(step_size, 0.0))
        except ComponentError as exc:
            # A failed read-ahead is not the step's failure: the read itself will report it.
            if getattr(exc, "failed_call", None) != "get_real" or isinstance(exc, LinkError):
                raise
            results = None
        if results is not None:
            for vrs, values in zip(self._prefetch, results[n_sets + 1:]):
                self._cache[vrs] = values
        self._prefetch = []
        self._after_step = True

    def terminate(self) -> None:
        self._call("terminate")

    def free(self) -> None:
        try:
            if self._broken is None:
                self._pending = []
                self._call("free")
        finally:
            self.close()

    # -- values --------------------------------------------------------------
    def get_real(self, vrs: Sequence[int]) -> list[float]:
        key = tuple(vrs)
        if not self._after_step:
            return self._call("get_real", list(key))
        # Reads right after a step: remember them so the next step reads ahead.
        if key not in self._prefetch and len(self._prefetch) < _MAX_PREFETCH:
            self._prefetch.append(key)
        if key in self._cache:
            return list(self._cache[key])
        return self._request([["get_real", list(key)]])[-1]

    def set_real(self, vrs: Sequence[int], values: Sequence[float]) -> None:
        self._defer("set_real", vrs, [float(v) for v in values])

    def get_integer(self, vrs: Sequence[int]) -> list[int]:
        return self._call("get_integer", list(vrs))

    def set_integer(self, vrs: Sequence[int], values: Sequence[int]) -> None:
        self._defer("set_integer", vrs, [int(v) for v in values])

    def get_boolean(self, vrs: Sequence[int]) -> list[bool]:
        return self._call("get_boolean", list(vrs))

    def set_boolean(self, vrs: Sequence[int], values: Sequence[bool]) -> None:
        self._defer("set_boolean", vrs, [bool(v) for v in values])

    def get_string(self, vrs: Sequence[int]) -> list[str]:
        return self._call("get_string", list(vrs))

    def set_string(self, vrs: Sequence[int], values: Sequence[str]) -> None:
        self._defer("set_string", vrs, [str(v) for v in values])

    # -- state ---------------------------------------------------------------
    def get_state(self) -> RemoteState:
        if not self.capabilities.can_get_and_set_state:
            return super().get_state()
        return RemoteState(self._call("get_state"))

    def set_state(self, state: RemoteState) -> None:
        if not self.capabilities.can_get_and_set_state:
            return super().set_state(state)
        self._call("set_state", state.handle)

    def free_state(self, state: RemoteState) -> None:
        if self._broken is None:
            self._call("free_state", state.handle)

    def serialize_state(self, state: RemoteState) -> bytes:
        if not self.capabilities.can_serialize_state:
            return super().serialize_state(state)
        return self._call("serialize_state", state.handle)

    def deserialize_state(self, data: bytes) -> RemoteState:
        if not self.capabilities.can_serialize_state:
            return super().deserialize_state(data)
        return RemoteState(self._call("deserialize_state", Blob(data)))


def address_options(address: str) -> dict[str, Any]:
    """The options in ``remote://HOST:PORT?...``: timeout and step_timeout [s], and CURVE keys.

    ``serverkey=HEX`` (or ``serverkey_file=PATH``) is the server's public key;
    this master's own key pair comes from ``clientkey=PATH`` or the file named
    by FLEXLAMBDA_CLIENT_KEY. ValueError, one line, for anything else.
    """
    options: dict[str, Any] = {}
    query = parse_qs(urlsplit(address).query, keep_blank_values=True)
    for key, values in query.items():
        if key not in _OPTIONS:
            raise ValueError(f"unknown option '{key}' in {address} (known: {', '.join(_OPTIONS)})")
        if len(values) > 1:
            raise ValueError(f"option '{key}' given twice in {address}")
    for key in ("timeout", "step_timeout"):
        if key in query:
            try:
                value = float(query[key][0])
            except ValueError:
                raise ValueError(f"{key} in {address} is not a number of seconds") from None
            if not 0 < value <= MAX_TIMEOUT:  # NaN and infinity fail too
                raise ValueError(f"{key}={query[key][0]} in {address}: expected seconds in (0, {MAX_TIMEOUT:g}]")
            options[key] = value
    if "serverkey" in query and "serverkey_file" in query:
        raise ValueError(f"give serverkey or serverkey_file in {address}, not both")
    server = None
    if "serverkey" in query:
        server = curve.parse_server_key(query["serverkey"][0])
    elif "serverkey_file" in query:
        server = curve.load_public(query["serverkey_file"][0])
    own = query["clientkey"][0] if "clientkey" in query else os.environ.get(curve.CLIENT_KEY_ENV) or None
    if server is None:
        if "clientkey" in query:
            raise ValueError(f"clientkey in {address} needs serverkey (the server's public key)")
        return options
    if not curve.available():
        raise ValueError("this ZeroMQ has no CURVE support (libzmq built without libsodium)")
    if own is None:
        raise ValueError(f"{address} names a server key, but this master has no key pair "
                         f"(clientkey=FILE.key_secret in the address, or {curve.CLIENT_KEY_ENV})")
    public, secret = curve.load_key_pair(own)
    options["keys"] = ClientKeys(server, public, secret)
    return options


def _from_spec(spec) -> RemoteComponent:
    """The master's factory for SSD components whose source is remote://HOST:PORT[?OPTIONS] (address_options)."""
    return RemoteComponent(spec.name, spec.source)


def _register() -> None:
    from ..master.system import register_scheme
    register_scheme("remote", _from_spec)


_register()
