"""HIL safety: every force that reaches the plant is limited, a fault holds them all at zero, a dead master trips the watchdog.

The mechanism is shown on the point-mass plant (fast to build, exact to
check); the robot's own spec is checked for a limit on each of its force
inputs, and one robot run through the command line shows a limit on the EE
force tripping end to end.
"""
import math
import select
import signal
import subprocess
import sys
import time

import pytest
from in_process import call_main

from flexlambda.cli import main
from flexlambda.cosim.master.component import ComponentError
from flexlambda.cosim.remote.client import RemoteComponent, RemoteFault
from flexlambda.cosim.remote.emulator import MASS_PLANT, HilEmulator, Limit
from flexlambda.cosim.remote.server import HardwareFault
from component_calls import vr

WATCHDOG = 0.3
H = 0.01


def _start(component, mass=1.0):
    component.instantiate()
    component.set_real(vr(component, "mass"), [mass])
    component.setup_experiment(0.0)
    component.enter_initialization_mode()
    component.exit_initialization_mode()


@pytest.fixture
def mass_emulator():
    emulator = HilEmulator(MASS_PLANT, period=1e-3, watchdog=None,
                           limits=[Limit("u", -1.0, 1.0), Limit("F_ext", -1.0, 1.0)])
    yield emulator
    emulator.free()


def _step_until_fault(emulator, commands, steps=200):
    """Apply ``commands(n)`` (name -> value) before each step; the fault and the step it came at."""
    for n in range(steps):
        names = list(commands(n))
        emulator.set_real(vr(emulator, *names), [commands(n)[k] for k in names])
        try:
            emulator.do_step(n * H, H)
        except HardwareFault as fault:
            return fault, n
    return None, steps


@pytest.mark.parametrize("name, value, words", [
    ("u", 5.0, "u = 5 outside [-1, 1]"),
    ("F_ext", -3.0, "F_ext = -3 outside [-1, 1]"),
    ("u", math.nan, "u = nan outside"),
    ("F_ext", math.inf, "F_ext = inf outside"),
])
def test_a_force_beyond_its_limit_latches_a_fault_and_every_force_is_held_at_zero(mass_emulator, name, value,
                                                                                  words):
    emulator = mass_emulator
    _start(emulator)
    fault, n = _step_until_fault(emulator, lambda n: {"u": 0.5, "F_ext": 0.25} if n < 10 else {name: value})
    assert fault is not None and words in str(fault) and "\n" not in str(fault)
    assert 10 <= n <= 12
    x, v = vr(emulator, "x", "v")
    time.sleep(0.05)
    (x1, v1), t1 = emulator.get_real([x, v]), emulator.get_real(vr(emulator, "hil_time"))[0]
    emulator.set_real(vr(emulator, "u", "F_ext"), [0.9, 0.9])  # commanded, within the limits: still held at zero
    time.sleep(0.1)
    with pytest.raises(HardwareFault):
        emulator.do_step(1.0, H)  # latches the newest sample on the way
    (x2, v2), t2 = emulator.get_real([x, v]), emulator.get_real(vr(emulator, "hil_time"))[0]
    assert t2 > t1 + 0.05
    assert v2 == v1  # no force at all acts any more (the mass plant has no friction)
    assert x2 == pytest.approx(x1 + v1 * (t2 - t1), abs=1e-9)
    assert emulator.get_integer(vr(emulator, "hil_fault")) == [1]


def test_a_plant_state_that_is_not_finite_is_a_fault(mass_emulator):
    _start(mass_emulator, mass=1e-320)  # a = u / m overflows
    fault, _ = _step_until_fault(mass_emulator, lambda n: {"u": 1.0})
    assert fault is not None and "the plant output" in str(fault) and "inf" in str(fault)


def test_a_step_far_ahead_of_the_plant_is_refused_at_once(mass_emulator):
    _start(mass_emulator)
    start = time.monotonic()
    with pytest.raises(ComponentError, match="at most 10 s ahead"):
        mass_emulator.do_step(1e6, H)
    assert time.monotonic() - start < 1.0


def test_every_force_input_needs_a_limit():
    with pytest.raises(ValueError, match="no limit on F_ext"):
        HilEmulator(MASS_PLANT, limits=[Limit("u", -1, 1)])


def test_the_robot_has_a_default_limit_on_every_force_that_reaches_it():
    from flexlambda.robot.hil.hil_command import DEFAULT_LIMITS, ROBOT_INPUTS, parse_limit, robot_spec

    spec = robot_spec(friction=False)
    assert set(spec.zeroed_on_fault) == set(ROBOT_INPUTS) == {"u1", "u2", "F_fric1", "F_fric2", "f_ee_x", "f_ee_y"}
    limited = {parse_limit(text).name for text in DEFAULT_LIMITS}
    assert set(spec.zeroed_on_fault) <= limited


@pytest.mark.parametrize("plant, words", [("mass", "no limit on F_ext"),
                                          ("robot", "no limit on u2, F_fric1, F_fric2, f_ee_x, f_ee_y")])
def test_the_command_line_refuses_a_force_without_a_limit(capsys, plant, words):
    limit = "u:-1:1" if plant == "mass" else "u1:-300:300"
    done = call_main(capsys, main, "hil-emulator", "--plant", plant, "--port", "0", "--no-default-limits",
                     "--limit", limit)
    assert done.returncode == 2 and done.stdout == ""
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and words in lines[0], done.stderr


def test_an_ee_force_beyond_its_limit_trips_the_robot_emulator(servers):
    emulator = servers.start("hil-emulator", "--watchdog", "0", "--limit", "f_ee_y:-2:2")
    plant = RemoteComponent("plant", emulator.address, timeout=10.0)
    plant.instantiate()
    plant.setup_experiment(0.0)
    plant.enter_initialization_mode()
    plant.exit_initialization_mode()
    fault = None
    for n in range(300):
        plant.set_real(vr(plant, "f_ee_y"), [-1.0 if n < 5 else -3.0])
        try:
            plant.do_step(n * 1e-3, 1e-3)
        except RemoteFault as exc:
            fault = exc
            break
    assert fault is not None and "f_ee_y = -3 outside [-2, 2]" in str(fault), fault
    plant.terminate()
    plant.free()
    assert "held at zero: u1, u2, F_fric1, F_fric2, f_ee_x, f_ee_y" in emulator.log_text()


MASTER = """
import sys
from flexlambda.cosim.remote.client import RemoteComponent
plant = RemoteComponent("plant", sys.argv[1], timeout=5.0)
vr = {name: v.value_reference for name, v in plant.variables.items()}
plant.instantiate()
plant.set_real([vr["mass"]], [1.0])
plant.setup_experiment(0.0)
plant.enter_initialization_mode()
plant.exit_initialization_mode()
n = 0
while True:
    plant.set_real([vr["u"]], [0.5])
    plant.do_step(n * 1e-3, 1e-3)
    plant.get_real([vr["x"], vr["v"]])
    n += 1
    if n == 100:
        print("stepping", flush=True)
"""


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGSTOP], ids=["master killed", "link silent"])
@pytest.mark.slow
def test_a_master_that_dies_mid_run_leaves_the_emulator_safe_within_its_watchdog(servers, sig):
    emulator = servers.start("hil-emulator", "--plant", "mass", "--watchdog", str(WATCHDOG),
                             "--session-timeout", "1")
    master = subprocess.Popen([sys.executable, "-c", MASTER, emulator.address], stdout=subprocess.PIPE, text=True)
    try:
        ready, _, _ = select.select([master.stdout], [], [], 60.0)
        assert ready and master.stdout.readline().strip() == "stepping"
        assert "FAULT" not in emulator.log_text()
        master.send_signal(sig)
        killed = time.monotonic()
        while "FAULT" not in emulator.log_text() and time.monotonic() - killed < WATCHDOG + 5.0:
            time.sleep(0.01)
        noticed = time.monotonic() - killed
    finally:
        master.send_signal(signal.SIGCONT)
        master.kill()
        master.wait(timeout=10)
        master.stdout.close()
    fault = [line for line in emulator.log_text().splitlines() if "FAULT" in line]
    assert len(fault) == 1, emulator.log_text()
    assert f"watchdog: no call from the master for more than {WATCHDOG:g} s" in fault[0]
    assert "held at zero: u, F_ext" in fault[0]
    assert noticed < WATCHDOG + 2.0  # its watchdog time, plus slack for a loaded machine
    # and the emulator still serves the next master once the dead one's session has lapsed
    time.sleep(1.2)
    plant = RemoteComponent("plant", emulator.address, timeout=5.0)
    plant.instantiate()
    plant.free()
    assert emulator.process.poll() is None


def test_the_emulator_takes_curve_keys_like_serve(servers, tmp_path):
    from flexlambda.cosim.remote.client import LinkError
    from flexlambda.cosim.remote.keys import generate

    for name in ("server", "master"):
        generate(tmp_path, name)
    emulator = servers.start("hil-emulator", "--plant", "mass", "--secret-key", str(tmp_path / "server.key_secret"),
                             "--allow-client", str(tmp_path))
    plant = RemoteComponent("plant", f"{emulator.address}&clientkey={tmp_path / 'master.key_secret'}", timeout=5.0)
    plant.instantiate()
    plant.free()
    with pytest.raises(LinkError, match="wants CURVE keys"):
        RemoteComponent("plant", emulator.address.split("?")[0], timeout=5.0)
