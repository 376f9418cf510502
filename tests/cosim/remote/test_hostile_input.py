"""A server that cannot be knocked over: malformed, oversized, out-of-order and random messages.

Every case is sent to a live ``flexlambda serve`` in a child process (the C
Mass FMU behind it) from a bare DEALER socket, as an attacker or a broken
master would; afterwards the server must still answer and serve a normal run.
"""
import json
import struct

import pytest
import zmq

from flexlambda.cosim.master.component import Capabilities, Component, Variable
from flexlambda.cosim.remote.client import RemoteComponent
from flexlambda.cosim.remote.server import ComponentServer


REPLY_TIMEOUT_MS = 5000


class RawClient:
    """A DEALER socket that sends any frames and reads the (decoded) reply, if one comes."""

    def __init__(self, address: str):
        host_port = address.split("://", 1)[1]
        self.context = zmq.Context()
        self.socket = self.context.socket(zmq.DEALER)
        self.socket.setsockopt(zmq.LINGER, 0)
        self.socket.connect(f"tcp://{host_port}")

    def send(self, frames, timeout_ms=REPLY_TIMEOUT_MS):
        self.socket.send_multipart(frames)
        if not self.socket.poll(timeout_ms):
            return None
        reply = self.socket.recv_multipart()
        return struct.unpack("<Q", reply[0])[0], json.loads(reply[1]), reply[2:]

    def call(self, *calls, request_id=7, blobs=()):
        return self.send([struct.pack("<Q", request_id), json.dumps({"calls": list(calls)}).encode(), *blobs])

    def close(self):
        self.socket.close()
        self.context.term()


@pytest.fixture(scope="module")
def mass_server(c_fmu, module_servers):
    """One server for the cases of this module (on each worker that runs some): each case hands its session
    back and checks that the server still serves, so the next case also meets a server that went on."""
    return module_servers.start("serve", str(c_fmu("Mass")))


@pytest.fixture
def raw(mass_server):
    client = RawClient(mass_server.address)
    yield client
    client.call(["free"])  # give the session back
    client.close()


def _vrs(server_address):
    probe = RemoteComponent("probe", server_address)
    try:
        return {name: v.value_reference for name, v in probe.variables.items()}
    finally:
        probe.close()


def _still_serves(server):
    probe = RemoteComponent("probe", server.address, timeout=5.0)
    try:
        assert "x" in probe.variables
        probe.instantiate()
        probe.free()
    finally:
        probe.close()
    assert server.process.poll() is None


INITIALIZE = [["instantiate"], ["setup_experiment", 0.0, None, None], ["enter_initialization_mode"],
              ["exit_initialization_mode"]]

# (name, calls or raw frames, expected kind, words in the error)
REFUSED = [
    ("body not JSON", [b"\x01" * 8, b"{nope"], "protocol", "not JSON"),
    ("body not UTF-8", [b"\x01" * 8, b"\xff\xfe\x00"], "protocol", "not JSON"),
    ("body a list", [b"\x01" * 8, b"[1, 2]"], "protocol", "not a JSON object"),
    ("nested 100000 deep", [b"\x01" * 8, b"[" * 100_000], "protocol", "nested too deeply"),
    ("deep inside a call", [["get_real", [[[[[[1]]]]]]]], "protocol", "whole numbers"),
    ("no calls", [b"\x01" * 8, b'{"calls": []}'], "protocol", "no list of calls"),
    ("a call not a list", [b"\x01" * 8, b'{"calls": [7]}'], "protocol", "list starting with its name"),
    ("an unknown call", [["rm_rf", "/"]], "protocol", "unknown call"),
    ("a call name that is a list", [[["describe"]]], "protocol", "list starting with its name"),
    ("too many frames", [b"\x01" * 8, b'{"calls": [["describe"]]}', *[b"x"] * 40], "protocol", "frames"),
    ("a missing blob", [b"\x01" * 8, b'{"calls": [["deserialize_state", {"$blob": 3}]]}', b"x"],
     "protocol", "missing binary frame"),
    ("a blob index that is a float", [b"\x01" * 8, b'{"calls": [["deserialize_state", {"$blob": 0.5}]]}', b"x"],
     "protocol", "missing binary frame"),
    ("do_step before instantiate", [["do_step", 0.0, 0.1]], "component", "not allowed now"),
    ("get_real before instantiate", [["get_real", [0]]], "component", "not allowed now"),
    ("step before initialization", [["instantiate"], ["do_step", 0.0, 0.1]], "component", "not allowed now"),
    ("instantiate twice", [["instantiate"], ["instantiate"]], "component", "not allowed now"),
    ("value reference out of range", [["instantiate"], ["get_real", [2 ** 31]]], "component",
     "no Real variable with value reference"),
    ("negative value reference", [["instantiate"], ["set_real", [-1], [1.0]]], "component",
     "no Real variable with value reference"),
    ("value reference of the wrong type", [["instantiate"], ["get_integer", [0]]], "component",
     "no Integer variable"),
    ("a value reference that is a string", [["instantiate"], ["get_real", ["0"]]], "protocol", "whole numbers"),
    ("fewer values than references", [["instantiate"], ["set_real", [0, 1], [1.0]]], "protocol",
     "as many values"),
    ("a value that is a string", [["instantiate"], ["set_real", [0], ["1"]]], "protocol", "must be a Real"),
    ("a NaN time", [b"\x01" * 8, b'{"calls": [["instantiate"], ["setup_experiment", NaN]]}'], "protocol",
     "finite number"),
    ("an infinite step", [*INITIALIZE, ["do_step", 0.0, 1e400]], "protocol", "finite number"),
    ("a negative step", [*INITIALIZE, ["do_step", 0.0, -1.0]], "protocol", "must not be negative"),
    ("extra arguments", [["instantiate", 1, 2]], "protocol", "takes no arguments"),
    ("an unknown state handle", [["instantiate"], ["set_state", 99]], "protocol", "no FMU state"),
    ("a state handle that is a list", [["instantiate"], ["free_state", [1]]], "protocol", "whole number"),
    ("deserialize without a frame", [["instantiate"], ["deserialize_state", "abc"]], "protocol", "binary frame"),
    ("a million value references", [["instantiate"], ["get_real", [0] * 1_000_001]], "protocol",
     "more than the limit"),
    ("a hundred thousand calls", [["get_state"]] * 100_000, "protocol", "more than the limit of 4096"),
    ("describe among other calls", [["describe"]] * 4000, "protocol", "the only call"),
    ("many state serializations", [["instantiate"], *[["serialize_state", 1]] * 17], "protocol",
     "serialize_state calls"),
    ("too many saved states", [*INITIALIZE, *[["get_state"]] * 1100], "component", "saved states already"),
]


@pytest.mark.parametrize("name, message, kind, words", REFUSED, ids=[case[0] for case in REFUSED])
def test_a_bad_request_is_refused_with_a_reason_and_the_server_goes_on(mass_server, raw, name, message, kind,
                                                                       words):
    if isinstance(message[0], bytes):
        reply = raw.send(message)
    else:
        reply = raw.call(*message)
    assert reply is not None, "no answer"
    _, body, _ = reply
    assert body["ok"] is False and body["kind"] == kind, body
    assert words in body["error"], body["error"]
    raw.call(["free"])
    _still_serves(mass_server)


def test_a_message_without_a_request_id_is_dropped_and_the_server_goes_on(mass_server, raw):
    logged = len(mass_server.log_text())  # the server's log so far (it served other cases before)
    assert raw.send([b"short", b'{"calls": [["describe"]]}'], timeout_ms=500) is None
    _, body, _ = raw.send([b"\x00" * 8])  # an id but no body: answered, with the reason
    assert body["kind"] == "protocol" and "needs a request id and a body" in body["error"]
    _still_serves(mass_server)
    assert "refused a malformed message" in mass_server.log_text()[logged:]


@pytest.mark.slow
def test_a_message_above_the_size_limit_is_refused_and_the_server_goes_on(c_fmu, servers, monkeypatch):
    monkeypatch.setenv("FLEXLAMBDA_MAX_MESSAGE_BYTES", "100000")
    server = servers.start("serve", str(c_fmu("Mass")))
    client = RawClient(server.address)
    try:
        # one frame above the limit: ZeroMQ drops the connection before the server holds it
        assert client.send([b"\x01" * 8, b" " * 200_000], timeout_ms=1000) is None
        # frames each below it, together above: refused with the reason
        _, body, _ = client.send([b"\x01" * 8, b'{"calls": [["deserialize_state", {"$blob": 0}]]}',
                                  b"x" * 60_000, b"y" * 60_000])
        assert body["kind"] == "protocol" and "larger than the limit of 100000" in body["error"]
    finally:
        client.close()
    _still_serves(server)


class _Odd(Component):
    """A component whose answers the server cannot encode (a bug of its own)."""

    name = "odd"
    variables = {"y": Variable("y", 0, "Real", "output")}
    capabilities = Capabilities()

    def instantiate(self): ...
    def setup_experiment(self, start_time, stop_time=None, tolerance=None): ...
    def enter_initialization_mode(self): ...
    def exit_initialization_mode(self): ...
    def do_step(self, current_time, step_size): ...
    def terminate(self): ...
    def free(self): ...
    def get_real(self, vrs): return [object() for _ in vrs]  # noqa: E704 - not JSON
    def set_real(self, vrs, values): ...
    def get_integer(self, vrs): return []  # noqa: E704
    def set_integer(self, vrs, values): ...
    def get_boolean(self, vrs): return []  # noqa: E704
    def set_boolean(self, vrs, values): ...
    def get_string(self, vrs): return []  # noqa: E704
    def set_string(self, vrs, values): ...


def test_an_answer_the_server_cannot_encode_is_an_error_reply_and_it_goes_on():
    import io
    import threading

    log = io.StringIO()
    server = ComponentServer(_Odd, log=log)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    client = RawClient(f"remote://127.0.0.1:{server.port}")
    try:
        _, body, _ = client.call(["instantiate"], ["get_real", [0]])
        assert body["ok"] is False and body["kind"] == "protocol" and "could not answer: TypeError" in body["error"]
        _, body, _ = client.call(["describe"])
        assert body["ok"] is True and body["results"][0]["name"] == "odd"
    finally:
        client.close()
        server.stop()
        thread.join(timeout=10)
    assert not thread.is_alive()
    assert "a request failed unexpectedly (TypeError" in log.getvalue()
