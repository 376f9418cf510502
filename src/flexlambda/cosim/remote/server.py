"""Serve one Component to a master over the remote protocol.

The server is generic: it hosts whatever ``Component`` its factory builds (a
local FMU for ``flexlambda serve``, the real-time plant for ``flexlambda
hil-emulator``) and maps each protocol call onto the method of that name.
It serves one master at a time; a master that goes silent for longer than
``session_timeout`` loses its session to the next one that asks, so a
crashed master does not block the server forever.

Nothing a peer sends can end it: every request is checked before it is acted
on (``validation``), a frame above the size limit never gets past ZeroMQ, and
whatever still goes wrong answering a request is answered as an error while
the server goes on. With ``keys`` (CURVE) only the masters whose public keys
are allowed get through the handshake, and the link is encrypted.
"""
from __future__ import annotations

import struct
import sys
import threading
import time
from typing import Any, Callable, TextIO

import zmq

from ..master.component import Component, ComponentError
from ..limits import limit
from .protocol import (CALLS, Blob, ProtocolError, check_bind_host, decode, describe_payload, encode,
                       tcp_endpoint)
from .keys import ServerKeys
from .validation import CallRefused, RequestChecker


class HardwareFault(ComponentError):
    """The served hardware (or its stand-in) reports a fault such as a drive limit."""


class _AllowedMasters:
    """The CURVE credentials check: a master's public key is one of the allowed ones."""

    def __init__(self, allowed: frozenset[bytes], say: Callable[[str], None]):
        self._allowed, self._say = allowed, say

    def callback(self, domain: str, key: bytes) -> bool:
        if key in self._allowed:
            return True
        self._say(f"refused a master whose public key is not allowed ({key.decode(errors='replace')[:8]}...)")
        return False


class ComponentServer:
    """A ROUTER socket answering remote-protocol calls with one component."""

    def __init__(self, factory: Callable[[], Component], host: str = "127.0.0.1", port: int = 0, *,
                 allow_remote: bool = False, once: bool = False, session_timeout: float = 10.0,
                 describe_extra: dict | None = None, log: TextIO | None = sys.stderr,
                 keys: ServerKeys | None = None):
        check_bind_host(host, allow_remote, authenticated=keys is not None)
        self._factory = factory
        self._component = factory()
        self._checker = RequestChecker(self._component.variables)
        self._once = once
        self._session_timeout = session_timeout
        self._describe_extra = describe_extra or {}
        self._log = log
        self._owner: bytes | None = None
        self._last_seen = 0.0
        self._states: dict[int, Any] = {}
        self._next_state = 1
        self._live = False  # the component has been instantiated and not yet freed
        self._served_a_session = False
        self._stop = threading.Event()
        self._context = zmq.Context()
        self._authenticator = None
        self.public_key = keys.public if keys is not None else None
        self._socket = self._context.socket(zmq.ROUTER)
        self._socket.setsockopt(zmq.LINGER, 0)
        if keys is not None:
            self._authenticate(keys)
        # A larger frame drops the connection inside ZeroMQ, before it is ever held here whole.
        self._socket.setsockopt(zmq.MAXMSGSIZE, limit("message_bytes"))
        try:
            self._socket.bind(tcp_endpoint(host, port))
        except BaseException:
            self._socket.close()
            if self._authenticator is not None:
                self._authenticator.stop()
            self._context.term()
            raise
        endpoint = self._socket.getsockopt_string(zmq.LAST_ENDPOINT)
        self.host = host
        self.port = int(endpoint.rsplit(":", 1)[1])

    def _authenticate(self, keys: ServerKeys) -> None:
        """CURVE on the socket: only the allowed masters' keys get through the handshake, and it is encrypted."""
        from zmq.auth.thread import ThreadAuthenticator

        self._authenticator = ThreadAuthenticator(self._context)
        self._authenticator.start()
        self._authenticator.configure_curve_callback("*", credentials_provider=_AllowedMasters(keys.allowed, self._say))
        self._socket.curve_secretkey = keys.secret
        self._socket.curve_publickey = keys.public
        self._socket.curve_server = True

    @property
    def component(self) -> Component:
        return self._component

    def stop(self) -> None:
        """Ask ``serve_forever`` to return (thread-safe)."""
        self._stop.set()

    def serve_forever(self) -> None:
        poller = zmq.Poller()
        poller.register(self._socket, zmq.POLLIN)
        try:
            while not self._stop.is_set():
                if not poller.poll(100):
                    continue
                frames = self._socket.recv_multipart(copy=True)
                identity, message = frames[0], frames[1:]
                try:
                    reply = self._answer(identity, message)
                except Exception as exc:  # a bug of ours or a component's: answer it and keep serving
                    self._say(f"a request failed unexpectedly ({type(exc).__name__}: {str(exc)[:200]})")
                    reply = self._error_reply(message, "protocol", f"the server could not answer: "
                                                                   f"{type(exc).__name__}")
                if reply is not None:
                    try:
                        self._socket.send_multipart([identity, *reply])
                    except zmq.ZMQError as exc:  # the peer went away; the next request is another's
                        self._say(f"could not send a reply: {exc}")
                if self._once and self._owner is None and not self._live and self._served_a_session:
                    break
        finally:
            self._release()
            self._socket.close()
            if self._authenticator is not None:
                self._authenticator.stop()
            self._context.term()

    # -- one request ---------------------------------------------------------
    @staticmethod
    def _error_reply(message: list[bytes], kind: str, error: str) -> list[bytes] | None:
        """An error answer to ``message`` if it carries a request id to answer to."""
        if not message or len(message[0]) != 8:
            return None
        (request_id,) = struct.unpack("<Q", message[0])
        return encode(request_id, {"ok": False, "index": 0, "kind": kind, "error": error})

    def _answer(self, identity: bytes, message: list[bytes]) -> list[bytes] | None:
        try:
            request_id, body = decode(message)
            calls = self._checker.calls(body)
        except ProtocolError as exc:
            self._say(f"refused a malformed message: {exc}")
            return self._error_reply(message, "protocol", str(exc))
        only_describe = all(call[0] == "describe" for call in calls)
        if not only_describe and not self._claim(identity):
            return encode(request_id, {"ok": False, "index": 0, "kind": "busy",
                                       "error": "the server is serving another master"})
        results = []
        has_blobs = False
        for index, (op, *args) in enumerate(calls):
            try:
                self._checker.check(op, args, len(self._states))
                results.append(self._call(op, args))
                self._checker.done(op)
            except HardwareFault as exc:
                return encode(request_id, {"ok": False, "index": index, "kind": "fault", "error": str(exc)})
            except ProtocolError as exc:
                return encode(request_id, {"ok": False, "index": index, "kind": "protocol", "error": f"{op}: {exc}"})
            except CallRefused as exc:
                return encode(request_id, {"ok": False, "index": index, "kind": "component", "error": str(exc)})
            except Exception as exc:  # the FMU's failure is the master's to handle, never the server's end
                text = str(exc) or type(exc).__name__
                return encode(request_id, {"ok": False, "index": index, "kind": "component",
                                           "error": f"{op}: {text}"})
            has_blobs = has_blobs or op == "serialize_state"
        return encode(request_id, {"ok": True, "results": results}, has_blobs)

    def _claim(self, identity: bytes) -> bool:
        now = time.monotonic()
        if self._owner not in (None, identity):
            if now - self._last_seen < self._session_timeout:
                return False
            self._say(f"the previous master has been silent for {now - self._last_seen:.1f} s; taking a new one")
            self._release()
        if self._owner is None:
            self._owner = identity
            self._served_a_session = True
            self._say("a master took the session")
        self._last_seen = now
        return True

    def _call(self, op: str, args: list) -> Any:
        if op not in CALLS:
            raise ProtocolError(f"unknown call '{op}'")
        c = self._component
        if op == "describe":
            return describe_payload(c.variables, c.capabilities, name=c.name, **self._describe_extra)
        if op == "instantiate":
            if self._live:
                raise ComponentError("the component is already instantiated")
            c.instantiate()
            self._live = True
            return None
        if op == "free":
            self._release()
            return None
        if op == "get_state":
            handle = self._next_state
            self._states[handle] = c.get_state()
            self._next_state += 1
            return handle
        if op in ("set_state", "free_state", "serialize_state"):
            state = self._state(args[0])
            if op == "free_state":
                c.free_state(self._states.pop(args[0]))
                return None
            result = getattr(c, op)(state)
            return Blob(result) if op == "serialize_state" else None
        if op == "deserialize_state":
            handle = self._next_state
            self._states[handle] = c.deserialize_state(args[0])
            self._next_state += 1
            return handle
        result = getattr(c, op)(*args)
        if op.startswith("get_"):
            return list(result)
        return None

    def _state(self, handle: Any) -> Any:
        try:
            return self._states[handle]
        except (KeyError, TypeError):
            raise ProtocolError(f"no FMU state with handle {handle!r}") from None

    def _release(self) -> None:
        """Free the instance (if any) and get a fresh component for the next session."""
        was_live, self._live = self._live, False
        self._owner = None
        for state in self._states.values():
            try:
                self._component.free_state(state)
            except Exception:
                pass
        self._states.clear()
        self._checker.reset()
        if was_live:
            try:
                self._component.free()
            except Exception as exc:
                self._say(f"freeing the component failed: {exc}")
            if not self._once and not self._stop.is_set():
                self._component = self._factory()

    def _say(self, text: str) -> None:
        if self._log is not None:
            print(f"flexlambda server: {text}", file=self._log, flush=True)
