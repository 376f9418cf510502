"""Faults in a remote setup: the master stops in bounded time and commands the safe state to what it still reaches.

The faults are injected from outside, as they happen on a bench: the server
process killed (SIGKILL), crashed (SIGSEGV, as a segfault inside its FMU
would), closing its socket on the way out (SIGTERM), frozen so that its reply
comes after the timeout (SIGSTOP), and the hardware stand-in reporting a
drive limit.
"""
import csv
import signal
import threading
import time

import pytest

from flexlambda.cosim.master.component import ComponentError
from flexlambda.cosim.remote.client import LinkError, RemoteComponent
from flexlambda.cosim.master.safe_stop import SafeState, read_safe_state, safe_stop
from component_calls import initialize, vr

from cosim_ssd import HEADER

from .conftest import run_cli, write_oscillator

TIMEOUT = 1.0
H = 1e-3




def _oscillate(mass, spring, steps, inject=None, inject_at=100):
    """Lock-step Jacobi loop of the oscillator; returns (steps done, the error, wall time after the injection)."""
    x_v, f1 = vr(mass, "x", "v"), vr(spring, "F1")
    x1_v1, f = vr(spring, "x1", "v1"), vr(mass, "F")
    y_mass, y_spring = mass.get_real(x_v), spring.get_real(f1)
    injected = None
    for n in range(steps):
        if n == inject_at and inject is not None:
            inject()
            injected = time.monotonic()
        try:
            mass.set_real(f, y_spring)
            spring.set_real(x1_v1, y_mass)
            mass.do_step(n * H, H)
            spring.do_step(n * H, H)
            y_mass, y_spring = mass.get_real(x_v), spring.get_real(f1)
        except ComponentError as exc:
            return n, exc, time.monotonic() - injected if injected else None
    return steps, None, None


@pytest.fixture
def killed_servers_unpack_into_tmp_path(tmp_path, monkeypatch):
    """A server killed here cannot remove its unpacked FMU: let it unpack into the test's own folder."""
    monkeypatch.setenv("TMPDIR", str(tmp_path))


@pytest.fixture(scope="module")
def mass_server(c_fmu, module_servers):
    """The mass's server, never harmed by these tests: one for the module, each test takes and frees its session."""
    return module_servers.start("serve", str(c_fmu("Mass")))


@pytest.fixture
def oscillator(mass_server, c_fmu, servers, killed_servers_unpack_into_tmp_path):
    spring_server = servers.start("serve", str(c_fmu("SpringDamper")))
    mass = RemoteComponent("mass", mass_server.address, timeout=TIMEOUT)
    spring = RemoteComponent("spring", spring_server.address, timeout=TIMEOUT)
    initialize(mass, {"m": 2.0, "x0": 0.1})
    initialize(spring, {"k": 50.0, "d": 0.5})
    yield mass, spring, spring_server
    for component in (mass, spring):
        try:
            component.free()
        except ComponentError:
            pass


@pytest.mark.parametrize("sig, reason", [(signal.SIGKILL, "connection .* lost"),
                                         (signal.SIGSEGV, "connection .* lost"),
                                         (signal.SIGTERM, "connection .* lost"),
                                         (signal.SIGSTOP, f"no answer .* within {TIMEOUT:g} s")])
def test_a_dead_or_silent_server_stops_the_loop_and_the_rest_goes_safe(oscillator, sig, reason):
    mass, spring, spring_server = oscillator
    done, error, after = _oscillate(mass, spring, 2000, inject=lambda: spring_server.signal(sig))
    assert 100 <= done < 2000
    assert isinstance(error, LinkError) and error.args[0].startswith("spring: ")
    assert after < TIMEOUT + 2.0  # bounded: at most the call timeout, plus slack for a loaded machine
    assert not spring.reachable and mass.reachable

    start = time.monotonic()
    report = safe_stop([mass, spring], SafeState.parse(["F=0"]), timeout=TIMEOUT)
    assert time.monotonic() - start < TIMEOUT + 2.0
    assert report.commanded == {"mass": {"F": 0.0}}
    assert report.unreachable == ["spring"]
    assert mass.get_real(vr(mass, "F")) == [0.0]  # the still-reachable component received it
    with pytest.raises(LinkError, match="no longer reachable"):
        spring.get_real(vr(spring, "F1"))


def test_the_run_command_stops_with_partial_results_and_a_non_zero_exit(tmp_path, c_fmu, servers,
                                                                      killed_servers_unpack_into_tmp_path):
    spring_server = servers.start("serve", str(c_fmu("SpringDamper")))
    ssd = write_oscillator(tmp_path, str(c_fmu("Mass")), spring_server.address + f"?timeout={TIMEOUT}", stop=5.0)
    stop_killing = threading.Event()

    def kill_a_second_into_the_session():  # not from the start: loading may take long on a busy machine
        while "took the session" not in spring_server.log_text():
            if stop_killing.wait(0.01):
                return
        if not stop_killing.wait(1.0):
            spring_server.signal(signal.SIGKILL)

    killer = threading.Thread(target=kill_a_second_into_the_session)
    killer.start()
    try:
        done, elapsed = run_cli("run", "--ssp", str(ssd), "--realtime", "--out", str(tmp_path / "out"))
    finally:
        stop_killing.set()
        killer.join()
    assert done.returncode != 0
    assert len(done.stderr.strip().splitlines()) == 1 and "spring" in done.stderr and "lost" in done.stderr
    assert elapsed < 5.0 + TIMEOUT + 8.0  # the run stops at the fault, with start-up, not after its 5 s
    with open(tmp_path / "out" / "result.csv") as table:
        rows = list(csv.reader(table))
    assert 100 < len(rows) - 1 < 5001  # the rows recorded up to the fault, header apart
    assert float(rows[-1][0]) < 5.0


def test_the_safe_state_reads_from_an_ssd_annotation(tmp_path):
    ssd = tmp_path / "SystemStructure.ssd"
    ssd.write_text(HEADER.format(name="s") + """
  <ssd:System name="s">
    <ssd:Annotations>
      <ssc:Annotation type="org.flexlambda.safe-state">
        <SafeState><Input name="u1" value="0"/><Input name="plant.u2" value="-0.5"/><Input name="brake" value="true"/></SafeState>
      </ssc:Annotation>
    </ssd:Annotations>
  </ssd:System>
</ssd:SystemStructureDescription>""")
    assert read_safe_state(ssd).values == {"u1": 0.0, "plant.u2": -0.5, "brake": True}
