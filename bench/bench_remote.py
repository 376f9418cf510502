"""Round-trip cost of one remote doStep with its values over loopback, in microseconds.

One communication step of a remote component is set_real(inputs) + do_step +
get_real(outputs); the client sends it as one message (the sets ride along,
the outputs are read ahead), so it costs one round trip. Printed beside it:
the same step on the FMU in-process, a bare get_real round trip, and a raw
ZeroMQ echo between two processes (the transport's floor on this machine).

    python bench/bench_remote.py [--steps N]
"""
import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "cosim"))

from conftest import CFMUs  # noqa: E402  (the tests' builder of the C FMUs)

from flexlambda.cosim.master.fmu_component import LocalFMU  # noqa: E402
from flexlambda.cosim.remote.client import RemoteComponent  # noqa: E402

ECHO = """
import sys, zmq
context = zmq.Context(); socket = context.socket(zmq.ROUTER)
port = socket.bind_to_random_port("tcp://127.0.0.1"); print(port, flush=True)
while True:
    frames = socket.recv_multipart()
    if frames[-1] == b"quit": break
    socket.send_multipart(frames)
"""


def per_call_us(function, steps: int, repeats: int = 5) -> float:
    """The median over repeats of the mean time per call."""
    results = []
    for _ in range(repeats):
        start = time.perf_counter()
        for n in range(steps):
            function(n)
        results.append((time.perf_counter() - start) / steps * 1e6)
    return statistics.median(results)


def initialized(component):
    component.instantiate()
    component.setup_experiment(0.0)
    component.enter_initialization_mode()
    component.exit_initialization_mode()
    return component


def zmq_echo_us(steps: int) -> float:
    import zmq

    server = subprocess.Popen([sys.executable, "-c", ECHO], stdout=subprocess.PIPE, text=True)
    try:
        port = int(server.stdout.readline())
        context = zmq.Context()
        socket = context.socket(zmq.DEALER)
        socket.setsockopt(zmq.LINGER, 0)
        socket.connect(f"tcp://127.0.0.1:{port}")
        payload = b"x" * 120
        us = per_call_us(lambda n: (socket.send_multipart([b"12345678", payload]), socket.recv_multipart()), steps)
        socket.send_multipart([b"0", b"quit"])
        socket.close()
        context.term()
        return us
    finally:
        try:
            server.wait(timeout=5)
        except subprocess.TimeoutExpired:
            server.kill()
            server.wait()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2000)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        fmu = CFMUs(Path(tmp))("Mass")
        server = subprocess.Popen([sys.executable, "-m", "flexlambda.cli", "serve", str(fmu), "--port", "0"],
                                  stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
        try:
            address = server.stdout.readline().strip()
            remote = initialized(RemoteComponent("mass", address))
            local = initialized(LocalFMU("mass", fmu))
            h = 1e-3
            inputs, outputs = [3], [4, 5]  # F; x, v

            def step(component):
                def one(n):
                    component.set_real(inputs, [1.0])
                    component.do_step(n * h, h)
                    component.get_real(outputs)
                return one

            remote_step = per_call_us(step(remote), args.steps)
            local_step = per_call_us(step(local), args.steps)
            remote_get = per_call_us(lambda n: remote._call("get_real", outputs), args.steps)
            remote.terminate(), remote.free(), local.terminate(), local.free()
        finally:
            server.terminate()
            server.wait(timeout=5)
        echo = zmq_echo_us(args.steps)
    print(f"loopback, C mass FMU, {args.steps} steps x 5 (median of the means):")
    print(f"  remote step (set_real + do_step + get_real, one round trip): {remote_step:8.1f} us")
    print(f"  same step in-process (LocalFMU):                            {local_step:8.1f} us")
    print(f"  remote get_real alone (one round trip):                     {remote_get:8.1f} us")
    print(f"  raw ZeroMQ echo between two processes (transport floor):    {echo:8.1f} us")


if __name__ == "__main__":
    main()
