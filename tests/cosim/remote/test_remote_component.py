"""A remote component behaves as the same FMU in-process: same calls, same numbers, clear errors."""
import socket
import time

import numpy as np
import pytest

from flexlambda.cosim.master.component import ComponentError
from flexlambda.cosim.master.fmu_component import LocalFMU
from flexlambda.cosim.remote.client import LinkError, RemoteComponent
from flexlambda.cosim.remote.server import ComponentServer
from flexlambda.cosim.master.run import cosimulate

from in_process import call_main

from flexlambda.cosim.command_line import main

from .conftest import write_oscillator


# One server of each FMU for the module: every test takes the session and frees it again.
@pytest.fixture(scope="module")
def mass_server(c_fmu, module_servers):
    return module_servers.start("serve", str(c_fmu("Mass")))


@pytest.fixture(scope="module")
def spring_server(c_fmu, module_servers):
    return module_servers.start("serve", str(c_fmu("SpringDamper")))


@pytest.mark.slow
@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel", "iterative"])
def test_lockstep_remote_gives_the_in_process_result(tmp_path, c_fmu, mass_server, spring_server, algorithm):
    mass, spring = c_fmu("Mass"), c_fmu("SpringDamper")
    local_dir, remote_dir = tmp_path / "local", tmp_path / "remote"
    local_dir.mkdir(), remote_dir.mkdir()
    served_mass, served_spring = mass_server, spring_server
    # A quarter of a second: a fifth of a period, the mass well on its way (each step is a round trip
    # per call, many of them for the iterative algorithm).
    local = cosimulate(write_oscillator(local_dir, str(mass), str(spring)), step=1e-3, stop=0.25,
                       algorithm=algorithm)
    remote = cosimulate(write_oscillator(remote_dir, served_mass.address, served_spring.address), step=1e-3,
                        stop=0.25, algorithm=algorithm)
    assert local.names == remote.names
    assert local.data.shape == remote.data.shape == (251, len(local.names))
    assert np.ptp(local.column("mass.x")) > 0.05  # it moves: the comparison means something
    np.testing.assert_allclose(remote.data, local.data, rtol=0, atol=1e-12)


def test_describe_matches_the_fmu_and_every_call_travels(c_fmu, mass_server):
    fmu = c_fmu("Mass")
    server = mass_server
    remote = RemoteComponent("mass", server.address)
    local = LocalFMU("mass", fmu)
    assert remote.variables == local.variables
    assert remote.capabilities == local.capabilities
    vr = {name: v.value_reference for name, v in remote.variables.items()}
    remote.instantiate()
    remote.set_real([vr["m"], vr["x0"]], [2.0, 0.5])
    remote.setup_experiment(0.0, 1.0)
    remote.enter_initialization_mode()
    remote.exit_initialization_mode()
    assert remote.get_real([vr["x"], vr["v"]]) == [0.5, 0.0]
    remote.set_real([vr["F"]], [4.0])
    remote.do_step(0.0, 0.1)
    state = remote.get_state()
    after_one = remote.get_real([vr["x"], vr["v"]])
    assert after_one == pytest.approx([0.5 + 0.5 * 2.0 * 0.01, 0.2], abs=1e-15)
    data = remote.serialize_state(state)
    assert isinstance(data, bytes) and data
    remote.do_step(0.1, 0.1)
    assert remote.get_real([vr["x"], vr["v"]]) != after_one
    remote.set_state(remote.deserialize_state(data))
    assert remote.get_real([vr["x"], vr["v"]]) == after_one
    remote.free_state(state)
    remote.terminate()
    remote.free()


def test_an_error_status_is_a_component_error_and_the_link_survives(mass_server):
    server = mass_server
    remote = RemoteComponent("mass", server.address)
    vr = {name: v.value_reference for name, v in remote.variables.items()}
    remote.instantiate()
    remote.set_real([vr["fail_at"]], [0.05])
    remote.setup_experiment(0.0)
    remote.enter_initialization_mode()
    remote.exit_initialization_mode()
    remote.do_step(0.0, 0.05)
    with pytest.raises(ComponentError, match="doStep") as failure:
        remote.do_step(0.05, 0.05)
    assert not isinstance(failure.value, LinkError)
    assert remote.reachable
    remote.terminate()
    remote.free()
    assert server.process.poll() is None  # the server outlives its FMU's failure


def test_nothing_listening_fails_at_once():
    with socket.socket() as probe:  # a port that was free a moment ago, with nothing behind it
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    start = time.monotonic()
    with pytest.raises(LinkError, match="nothing answers"):
        RemoteComponent("ghost", f"remote://127.0.0.1:{port}", timeout=3.0)
    assert time.monotonic() - start < 3.0 + 2.0


def test_a_second_master_is_refused_while_the_first_holds_the_session(mass_server):
    server = mass_server
    first = RemoteComponent("mass", server.address)
    first.instantiate()
    second = RemoteComponent("mass", server.address)  # describing is always allowed
    with pytest.raises(LinkError, match="another master"):
        second.instantiate()
    first.free()
    third = RemoteComponent("mass", server.address)
    third.instantiate()  # the session is free again
    third.free()


def test_listening_beyond_loopback_needs_an_explicit_option(c_fmu, capsys):
    with pytest.raises(ValueError, match="allow-remote"):
        ComponentServer(lambda: LocalFMU("mass", c_fmu("Mass")), host="0.0.0.0", port=0)
    done = call_main(capsys, main, "serve", str(c_fmu("Mass")), "--host", "0.0.0.0", "--port", "0")
    assert done.returncode == 2
    assert "allow-remote" in done.stderr and len(done.stderr.strip().splitlines()) == 1
