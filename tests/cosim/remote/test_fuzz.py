"""A seeded fuzz of a live server: 10,000 random and mutated messages, then a normal run.

The messages come in episodes that walk the FMI life cycle (so every phase is
reached), each message mutated with some probability, with purely random
frames in between. The server (``flexlambda serve`` in a child process, the C
Mass FMU behind it) must answer every message that carries a request id
within the timeout, drop the others, keep its memory bounded and afterwards
give a co-simulation the same numbers as the FMU in this process.
"""
import pytest
import json
import math
import random
import struct
from pathlib import Path

import numpy as np

from flexlambda.cosim.master.run import cosimulate
from flexlambda.cosim.remote.protocol import CALLS

from .conftest import write_oscillator
from .test_hostile_input import RawClient

SEED = 20261217
MESSAGES = 10_000
REPLY_TIMEOUT_MS = 5000
RSS_GROWTH_MB = 60  # after the warm-up; the FMU's instances come and go all the time

ODD_VALUES = [None, True, False, -1, 0, 1, 2 ** 31, -(2 ** 31) - 1, 2 ** 64, 10 ** 30, 1e308, -1e308, math.nan,
              math.inf, -math.inf, 0.5, "", "x" * 1000, "describe", [], {}, [[[]]], [0] * 100, {"$blob": 0},
              {"$blob": 9}, {"$blob": -1}, {"$blob": "0"}, {"calls": []}]


def _rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    raise AssertionError("no VmRSS")


def _episode(vr, rng):
    """A valid life cycle of requests (calls, blobs), with a few random steps and reads."""
    yield [["describe"]], []
    yield [["instantiate"], ["set_real", [vr["m"], vr["x0"]], [2.0, 0.1]]], []
    yield [["setup_experiment", 0.0, None, None], ["enter_initialization_mode"], ["exit_initialization_mode"]], []
    for n in range(rng.randrange(1, 6)):
        yield [["set_real", [vr["F"]], [rng.uniform(-5, 5)]], ["do_step", n * 1e-3, 1e-3],
               ["get_real", [vr["x"], vr["v"]]]], []
    yield [["get_state"]], []
    yield [["serialize_state", 1]], []
    yield [["deserialize_state", {"$blob": 0}]], [b"\0" * rng.choice((0, 8, 64, 4096))]
    yield [["set_state", rng.randrange(1, 4)], ["free_state", rng.randrange(1, 4)]], []
    yield [["terminate"]], []
    yield [["free"]], []


def _mutate_value(value, rng, depth=0):
    if depth > 3 or not isinstance(value, list) or not value or rng.random() < 0.3:
        return rng.choice(ODD_VALUES) if rng.random() < 0.8 else rng.choice(CALLS)
    value = list(value)
    i = rng.randrange(len(value))
    action = rng.random()
    if action < 0.6:
        value[i] = _mutate_value(value[i], rng, depth + 1)
    elif action < 0.8:
        del value[i]
    else:
        value.insert(i, rng.choice(ODD_VALUES))
    return value


def _mutate(request_id, calls, blobs, rng):
    """The frames of a request, mutated one way or another."""
    kind = rng.randrange(6)
    if kind == 0:  # the JSON structure
        body = json.dumps({"calls": _mutate_value(calls, rng)}).encode()
    elif kind == 1:  # calls repeated or renamed
        calls = [list(c) for c in calls] * rng.randrange(1, 60)
        calls[rng.randrange(len(calls))][0] = rng.choice(CALLS)
        body = json.dumps({"calls": calls}).encode()
    else:
        body = bytearray(json.dumps({"calls": calls}).encode())
    if kind == 2:  # bytes flipped
        for _ in range(rng.randrange(1, 4)):
            body[rng.randrange(len(body))] = rng.randrange(256)
    elif kind == 3:  # truncated, or with bytes inserted
        cut = rng.randrange(len(body))
        body = body[:cut] if rng.random() < 0.5 else body[:cut] + rng.randbytes(rng.randrange(1, 20)) + body[cut:]
    frames = [struct.pack("<Q", request_id), bytes(body), *blobs]
    if kind == 4:  # the frames themselves
        choice = rng.randrange(4)
        if choice == 0:
            frames[0] = rng.randbytes(rng.choice((0, 4, 7, 9, 16)))
        elif choice == 1:
            frames = frames[:1]
        elif choice == 2:
            frames += [rng.randbytes(rng.randrange(0, 100)) for _ in range(rng.randrange(1, 30))]
        else:
            frames.insert(1, rng.randbytes(8))
    if kind == 5:  # nesting
        depth = rng.choice((10, 1000, 100_000))
        frames[1] = (b'{"calls": ' + b"[" * depth + b'"describe"' + b"]" * depth + b"}")
    return frames


def _random(request_id, rng):
    """Frames with no relation to the protocol, some with a well-formed id."""
    frames = [rng.randbytes(rng.randrange(0, 64)) for _ in range(rng.randrange(1, 6))]
    if rng.random() < 0.5:
        frames[0] = struct.pack("<Q", request_id)
    if rng.random() < 0.3 and len(frames) > 1:
        frames[1] = json.dumps(_mutate_value([["describe"]], rng)).encode()
    return frames


@pytest.mark.slow
def test_the_server_survives_a_fuzz_and_then_serves_a_normal_run(tmp_path, c_fmu, servers):
    rng = random.Random(SEED)
    server = servers.start("serve", str(c_fmu("Mass")))
    client = RawClient(server.address)
    from .test_hostile_input import _vrs
    vr = _vrs(server.address)
    counts = {"ok": 0, "protocol": 0, "component": 0, "busy": 0, "dropped": 0}
    rss = []
    sent = 0
    try:
        while sent < MESSAGES:
            for calls, blobs in _episode(vr, rng):
                sent += 1
                request_id = sent
                roll = rng.random()
                if roll < 0.35:
                    frames = _random(request_id, rng)
                elif roll < 0.85:
                    frames = _mutate(request_id, calls, blobs, rng)
                else:
                    frames = [struct.pack("<Q", request_id), json.dumps({"calls": calls}).encode(), *blobs]
                client.socket.send_multipart(frames)
                if len(frames[0]) != 8:
                    counts["dropped"] += 1  # nothing to answer to
                else:
                    assert client.socket.poll(REPLY_TIMEOUT_MS), f"message {sent} got no answer: {frames!r:.300}"
                    reply = client.socket.recv_multipart()
                    assert reply[0] == frames[0]  # the id it was sent, echoed
                    body = json.loads(reply[1])
                    counts["ok" if body["ok"] else body["kind"]] += 1
                if sent % 500 == 0:
                    rss.append(_rss_mb(server.process.pid))
                if sent >= MESSAGES:
                    break
        assert client.call(["free"])[1]["ok"]
    finally:
        client.close()
    assert server.process.poll() is None
    assert sum(counts.values()) == MESSAGES
    assert counts["ok"] > 400 and counts["protocol"] > 3000 and counts["component"] > 500, counts
    assert max(rss) - rss[1] < RSS_GROWTH_MB, rss
    print(f"fuzz: {counts}; server RSS {rss[0]:.0f} -> {max(rss):.0f} MB")

    mass, spring = c_fmu("Mass"), c_fmu("SpringDamper")
    (tmp_path / "local").mkdir(), (tmp_path / "remote").mkdir()
    local = cosimulate(write_oscillator(tmp_path / "local", str(mass), str(spring)), step=1e-3, stop=0.5)
    remote = cosimulate(write_oscillator(tmp_path / "remote", server.address, str(spring)), step=1e-3, stop=0.5)
    np.testing.assert_array_equal(remote.data, local.data)
