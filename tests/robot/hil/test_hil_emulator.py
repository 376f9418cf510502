"""The robot's hardware stand-in (``flexlambda hil-emulator``): its connectors and its drive limit."""
from flexlambda.cosim.master.component import ComponentError
from flexlambda.cosim.master.safe_stop import SafeState, safe_stop
from flexlambda.cosim.remote.client import RemoteComponent, RemoteFault
from flexlambda.cosim.remote.emulator import HilEmulator
from flexlambda.cosim.ssp import read_system
from component_calls import initialize, vr

TIMEOUT = 1.0




def test_the_robot_emulator_offers_the_plant_connectors_of_the_system():
    from flexlambda.robot.hil.hil_command import DEFAULT_LIMITS, parse_limit, robot_spec
    from flexlambda.robot.parameters import project_ssp_dir

    with read_system(project_ssp_dir() / "LambdaRobot.ssd") as system:
        connectors = system.components["plant"].connectors
    emulator = HilEmulator(robot_spec(friction=False), limits=[parse_limit(t) for t in DEFAULT_LIMITS])
    for name, connector in connectors.items():
        variable = emulator.variables.get(name)
        assert variable is not None, name
        assert variable.causality == connector.kind, name
        if connector.unit is not None:
            assert variable.unit == connector.unit, name


def test_the_emulator_reports_a_drive_limit_and_accepts_the_safe_command(servers):
    emulator = servers.start("hil-emulator", "--plant", "mass", "--limit", "u:-1:1", "--watchdog", "0")
    plant = RemoteComponent("plant", emulator.address, timeout=TIMEOUT)
    initialize(plant, {"mass": 1.0})
    u, x = vr(plant, "u"), vr(plant, "x", "v")
    error = None
    for n in range(1000):
        plant.set_real(u, [0.5 if n < 20 else 5.0])  # the command exceeds the drive's limit at step 20
        try:
            plant.do_step(n * 0.01, 0.01)
        except ComponentError as exc:
            error = exc
            break
        plant.get_real(x)
    assert isinstance(error, RemoteFault)
    assert "drive limit: u = 5 outside [-1, 1]" in str(error)
    assert 20 <= n <= 22 and plant.reachable

    report = safe_stop({"plant": plant}, SafeState({"u": 0.0}))
    assert report.commanded == {"plant": {"u": 0.0}} and not report.unreachable and not report.failed
    assert plant.get_real(u) == [0.0]
    assert plant.get_integer(vr(plant, "hil_fault")) == [1]
    plant.terminate()
    plant.free()
    assert "after the fault the master commands u=0" in emulator.log_text()
