"""An FMU in a child process of its own: ``flexlambda run --isolate COMPONENT``.

An FMU that crashes (a segfault in its code) or hangs takes an in-process
master with it: no safe state can be sent, and a hang can only be ended from
outside. Isolated, the FMU runs in a child (``python -m flexlambda.cosim serve
FMU --once``) that the master reaches over the remote protocol, on a private
channel: loopback only, and CURVE keys made for this one run, so no other
process on the machine can drive it. Every call has a timeout (the watchdog):
a crash ends the waiting call at once (the link is watched), a hang after the
timeout; either is an ordinary component failure: one line, the safe state to
the rest of the system, the rows kept. The child dies with its master
(Linux: PR_SET_PDEATHSIG) and is reaped when the component is freed.
"""
from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

from ..master.component import ComponentError
from .client import ClientKeys, RemoteComponent

STEP_TIMEOUT_ENV = "FLEXLAMBDA_ISOLATE_STEP_TIMEOUT"  # [s] a step of an isolated FMU may take before it
DEFAULT_STEP_TIMEOUT = 10.0                           # counts as hung (default 10)
CALL_TIMEOUT = 5.0  # [s] any other call
START_TIMEOUT = 60.0  # [s] until the child announces its address


def _die_with_parent() -> None:
    """In the child, before exec: SIGKILL when the master's process ends (Linux; elsewhere nothing)."""
    try:
        import ctypes

        ctypes.CDLL(None).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except Exception:
        pass


def _step_timeout() -> float:
    text = os.environ.get(STEP_TIMEOUT_ENV)
    if text is None:
        return DEFAULT_STEP_TIMEOUT
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not 0 < value <= 3600:
        raise ComponentError(f"{STEP_TIMEOUT_ENV}={text!r}: expected seconds in (0, 3600]")
    return value


class IsolatedFMU(RemoteComponent):
    """A Component whose FMU runs in a child process; see the module doc."""

    def __init__(self, name: str, fmu: str | Path, *, timeout: float = CALL_TIMEOUT,
                 step_timeout: float | None = None):
        from . import keys as curve

        step_timeout = step_timeout if step_timeout is not None else _step_timeout()

        if not curve.available():
            raise ComponentError(f"{name}: --isolate needs ZeroMQ with CURVE (libsodium) for its private channel")
        self._folder = Path(tempfile.mkdtemp(prefix="flexlambda-isolate-"))
        self._child = None
        try:
            server_public, server_secret = curve.generate(self._folder, "server")
            client_public, client_secret = curve.generate(self._folder, "master")
            self._child = subprocess.Popen(
                [sys.executable, "-m", "flexlambda.cosim", "serve", str(fmu), "--name", name, "--port", "0",
                 "--host", "127.0.0.1", "--once", "--secret-key", str(server_secret),
                 "--allow-client", str(client_public)],
                stdout=subprocess.PIPE, stderr=open(self._folder / "child.log", "w"), text=True,
                preexec_fn=_die_with_parent if sys.platform.startswith("linux") else None,
                env={**os.environ, "PYTHONUNBUFFERED": "1"})
            address = self._announced(name)
            own_public, own_secret = curve.load_key_pair(client_secret)
            server = curve.load_public(server_public)
            super().__init__(name, address.split("?", 1)[0], timeout=timeout, step_timeout=step_timeout,
                             keys=ClientKeys(server, own_public, own_secret))
        except BaseException:
            self._end_child()
            raise

    def _announced(self, name: str) -> str:
        import select

        ready, _, _ = select.select([self._child.stdout], [], [], START_TIMEOUT)
        line = self._child.stdout.readline().strip() if ready else ""
        if not line.startswith("remote://"):
            self._child.poll()
            log = (self._folder / "child.log").read_text(errors="replace").strip().splitlines()
            reason = log[-1] if log else f"no address within {START_TIMEOUT:g} s"
            raise ComponentError(f"{name}: the isolated FMU did not start: {reason}")
        return line

    def free(self) -> None:
        try:
            super().free()
        finally:
            self._end_child()

    def close(self) -> None:
        super().close()
        self._end_child()

    def _end_child(self) -> None:
        child, self._child = getattr(self, "_child", None), None
        if child is not None:
            try:
                child.wait(timeout=2.0)  # --once: it exits when its session has ended
            except subprocess.TimeoutExpired:
                child.kill()
                child.wait(timeout=5.0)
            if child.stdout is not None:
                child.stdout.close()
        folder = getattr(self, "_folder", None)
        if folder is not None:
            shutil.rmtree(folder, ignore_errors=True)
            self._folder = None

    @property
    def exit_code(self) -> int | None:
        """How the child ended (None while it runs)."""
        return None if self._child is None else self._child.poll()
