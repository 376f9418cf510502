"""The robot's four FMUs against the library functions they wrap, their rollback, and their descriptions.

Each FMU runs through fmpy in a fresh interpreter that can import neither
flexlambda nor lxml (what a host with numpy and scipy has); the library side
runs here with the same inputs. The FMUs are built once per session (conftest.py).
"""
import json
import subprocess
import sys
import sysconfig
import textwrap
import zipfile

import numpy as np
import pytest
from lxml import etree

from flexlambda.cosim.errors import UserError
from flexlambda.robot.fmus.build_command import build_all, build_component_fmu
from flexlambda.robot.project import ssp_dir

SSP = ssp_dir()

_PRELUDE = f"""
import sys, json
sys.path.append({sysconfig.get_paths()["purelib"]!r})
import importlib.util
assert importlib.util.find_spec("flexlambda") is None, "flexlambda is importable in the child"
from fmpy import extract, read_model_description as _read_model_description
from fmpy.fmi2 import FMU2Slave

def _release_pythonfmu_guards():
    # A host that frees pythonfmu FMUs must reset the binaries' static interpreter guard
    # before exit (flexlambda/cosim/pythonfmu_compat/wrapper_guard.py, point 4; the master does it in
    # LocalFMU.free, which this flexlambda-free child cannot import): else it may abort.
    import ctypes
    with open("/proc/self/maps") as maps:
        paths = {{line.split(None, 5)[5].strip() for line in maps if len(line.split(None, 5)) == 6}}
    for path in sorted(p for p in paths if p.endswith(".so") and "/binaries/" in p):
        reset = getattr(ctypes.CDLL(path), "finalizePythonInterpreter", None)
        if reset is not None:
            reset()

import atexit
atexit.register(_release_pythonfmu_guards)

_read = {{}}

def read_model_description(path):
    # fmpy reads the XML with lxml (once per FMU, here); the FMU's own code must do without it
    if path in _read:
        return _read[path]
    md = _read[path] = _read_model_description(path)
    for name in [name for name in sys.modules if name == "lxml" or name.startswith("lxml.")]:
        del sys.modules[name]
    sys.modules["lxml"] = None
    return md

def instance(path, name="a", start=0.0, booleans=None, strings=None, integers=None, exit=True):
    md = read_model_description(path)
    vr = {{v.name: v.valueReference for v in md.modelVariables}}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(path), modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName=name)
    fmu.instantiate()
    fmu.setupExperiment(startTime=start)
    fmu.enterInitializationMode()
    for key, value in (booleans or {{}}).items():
        fmu.setBoolean([vr[key]], [value])
    for key, value in (strings or {{}}).items():
        fmu.setString([vr[key]], [value])
    for key, value in (integers or {{}}).items():
        fmu.setInteger([vr[key]], [value])
    if exit:
        fmu.exitInitializationMode()
    return fmu, vr
"""


def run_child(code: str, *args) -> object:
    """Run ``code`` in an isolated interpreter; it prints one JSON document."""
    result = subprocess.run([sys.executable, "-I", "-S", "-c", _PRELUDE + textwrap.dedent(code), *map(str, args)],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-3000:]
    return json.loads(result.stdout.strip().splitlines()[-1])


def ssv(name):
    from flexlambda.cosim.fmu.parameter_variables import declared_parameters

    return {item.name: item.start for item in declared_parameters(SSP / name)}


# -- each FMU against its library function -------------------------------------------

H = 1e-3


def plant_inputs(k):
    """A deterministic input history: drive forces, friction, EE force."""
    return [5.0 * np.sin(0.3 * k), -4.0 + 0.1 * k, -1.5, 0.7 * np.cos(k), 0.2, -0.3 * (k % 3)]


PLANT_RUN = """
fmu, vr = instance(sys.argv[1], integers={"n_modes": int(sys.argv[3])})
names = [v.name for v in read_model_description(sys.argv[1]).modelVariables if v.causality == "output"]
inputs = json.loads(sys.argv[2])
rows = [fmu.getReal([vr[n] for n in names])]
for k, u in enumerate(inputs):
    fmu.setReal([vr[n] for n in ("u1", "u2", "F_fric1", "F_fric2", "f_ee_x", "f_ee_y")], u)
    fmu.doStep(k * 1e-3, 1e-3)
    rows.append(fmu.getReal([vr[n] for n in names]))
fmu.terminate(); fmu.freeInstance()
print(json.dumps(rows))
"""


@pytest.mark.parametrize("n_modes", [1, 2, 3])
def test_plant_fmu_matches_plant(robot_fmus, n_modes):
    """Every output, the sensor channels included, for the plant's own mode count under a fixed interface."""
    from flexlambda.robot.model.plant import Plant, equilibrium_state, one_mode_coordinates
    from flexlambda.robot.model.robot import RobotModel
    from flexlambda.robot.model.sensors import SensorModel

    inputs = [[float(v) for v in plant_inputs(k)] for k in range(60)]
    rows = np.array(run_child(PLANT_RUN, robot_fmus["plant"], json.dumps(inputs), n_modes))

    params = {**ssv("robot.ssv"), **ssv("sensors.ssv"), "n_modes": n_modes}
    model = RobotModel(params)
    plant = Plant(model, equilibrium_state(model, params["x_ee_start"], params["y_ee_start"]), 5e-4)
    sensors = SensorModel(params)

    def outputs():
        q, qd = one_mode_coordinates(model, plant.q, plant.qd)
        return [*q, *qd, *plant.r_ee, plant.strain, *sensors.read(plant.time, plant.q, plant.qd)]

    expected = [outputs()]
    for u in inputs:
        plant.advance(H, (u[0] + u[2], u[1] + u[3]), (u[4], u[5]))
        expected.append(outputs())
    assert np.abs(rows - np.array(expected)).max() <= 1e-12
    assert np.ptp(rows[:, 0]) > 1e-4  # the carts did move
    assert np.ptp(rows[:, 4]) > 1e-6  # and the link deflected


FRICTION_RUN = """
fmu, vr = instance(sys.argv[1])
velocities = json.loads(sys.argv[2])
fmu.setReal([vr["v1"], vr["v2"]], velocities[0])
rows = [fmu.getReal([vr["F_fric1"], vr["F_fric2"]])]
for k, v in enumerate(velocities):
    fmu.setReal([vr["v1"], vr["v2"]], v)
    fmu.doStep(k * 1e-3, 1e-3)
    rows.append(fmu.getReal([vr["F_fric1"], vr["F_fric2"]]))
fmu.terminate(); fmu.freeInstance()
print(json.dumps(rows))
"""


def test_friction_fmu_matches_lugre(robot_fmus):
    from flexlambda.robot.model.friction import LuGre, LuGreParameters

    velocities = [[0.02 * np.sin(0.2 * k), -0.001 * k + 0.01] for k in range(80)]
    rows = np.array(run_child(FRICTION_RUN, robot_fmus["friction"], json.dumps(velocities)))

    lugre = LuGre(LuGreParameters.from_mapping(ssv("friction.ssv")))
    # the output is held from the end of initialization (v = 0 then) to the first step
    expected = [lugre.force_on_cart([0.0, 0.0])]
    for v in velocities:
        expected.append(lugre.step(v, H)[0])
    assert np.abs(rows - np.array(expected)).max() <= 1e-12
    assert np.abs(rows).max() > 1.0


LOAD_RUN = """
fmu, vr = instance(sys.argv[1], start=0.25)
rows = [fmu.getReal([vr["f_ee_x"], vr["f_ee_y"]])]
t, h = 0.25, 0.0
for k in range(400):
    h = 1e-3 if k % 2 else 2.5e-3  # a variable communication step
    fmu.doStep(t, h)
    t += h
    rows.append(fmu.getReal([vr["f_ee_x"], vr["f_ee_y"]]))
fmu.terminate(); fmu.freeInstance()
print(json.dumps(rows))
"""


def test_load_fmu_matches_eq_19_20(robot_fmus):
    from flexlambda.robot.model.loads import EEForceParameters, ee_force, ee_force_average

    rows = np.array(run_child(LOAD_RUN, robot_fmus["load"]))
    p = EEForceParameters.from_mapping(ssv("load.ssv"))
    expected, t = [ee_force(0.25, p)], 0.25
    for k in range(400):
        h = 1e-3 if k % 2 else 2.5e-3
        expected.append(ee_force_average(t, h, p))
        t += h
    assert np.abs(rows - np.array(expected)).max() <= 1e-12
    assert rows[:, 0].max() > 1.0  # the step window was crossed


CONTROLLER_RUN = """
fmu, vr = instance(sys.argv[1], strings={"controller": sys.argv[3]})
measured = json.loads(sys.argv[2])
names = "s1 s2 alpha1 alpha2 qe1 v1 v2 dalpha1 dalpha2 dqe1".split()
outs = "u1 u2 d_hat1 d_hat2 x_ee_d y_ee_d strain_d".split()
rows = []
for k, m in enumerate(measured):
    fmu.setReal([vr[n] for n in names], m)
    fmu.doStep(k * 2e-3, 2e-3)  # two samples per communication step
    rows.append(fmu.getReal([vr[n] for n in outs]))
fmu.terminate(); fmu.freeInstance()
print(json.dumps(rows))
"""


@pytest.mark.parametrize("kind", ["nlc-dob", "nlc-mdob"])
def test_controller_fmu_matches_controllers(robot_fmus, kind):
    from flexlambda.robot.control.controllers import build_controller
    from flexlambda.robot.model.plant import equilibrium_state
    from flexlambda.robot.model.robot import RobotModel

    robot = ssv("robot.ssv")
    params = {**robot, **ssv("controller.ssv"), **ssv("gains.ssv"), "controller": kind}
    model = RobotModel(robot)
    q0, qd0 = model.expand(equilibrium_state(model, robot["x_ee_start"], robot["y_ee_start"]))
    # measurements a little off the rest state, so that the feedback and the observer act
    measured = [np.concatenate([q0 + 1e-4 * np.sin(k + np.arange(5)), qd0 + 1e-3 * np.cos(k + np.arange(5))])
                for k in range(150)]
    rows = np.array(run_child(CONTROLLER_RUN, robot_fmus["controller"], json.dumps([m.tolist() for m in measured]),
                              kind))

    ctrl = build_controller(params, model=model)
    expected = []
    for k, m in enumerate(measured):
        for j in range(2):
            u = ctrl.update((2 * k + j) * 1e-3, m[:5], m[5:])
        expected.append([u[0], u[1], ctrl.d_hat[0], ctrl.d_hat[1], *ctrl.desired((k + 1) * 2e-3)])
    assert np.abs(rows - np.array(expected)).max() <= 1e-12 * max(1.0, np.abs(expected).max()), np.abs(rows - np.array(expected)).max()
    assert np.abs(rows[:, 2:4]).max() > 0  # the observer estimated something


# -- rollback ---------------------------------------------------------------------

ROLLBACK = """
path, kind = sys.argv[1], sys.argv[2]
inputs = {
    "plant": ["u1", "u2", "F_fric1", "F_fric2", "f_ee_x", "f_ee_y"],
    "friction": ["v1", "v2"],
    "load": [],
    "controller": "s1 s2 alpha1 alpha2 qe1 v1 v2 dalpha1 dalpha2 dqe1".split(),
}[kind]
md = read_model_description(path)
outputs = [v.name for v in md.modelVariables if v.causality == "output"]

def run(fmu, vr, start, stop):
    rows = []
    for k in range(start, stop):
        base = [0.0] * 10
        if kind == "controller":
            base = [0.0345, -0.59, -2.4665, -0.6751, 0.0, 0, 0, 0, 0, 0]
        values = [base[i] + 0.01 * ((k * 7 + 3 * i) % 5 - 2) for i in range(len(inputs))]
        if inputs:
            fmu.setReal([vr[n] for n in inputs], values)
        fmu.doStep(k * 1e-3, 1e-3)
        rows.append(fmu.getReal([vr[n] for n in outputs]))
    return rows

fmu, vr = instance(path, "first")
run(fmu, vr, 0, 230)  # past the motion start and into the load's step window
state = fmu.getFMUstate()
blob = fmu.serializeFMUstate(state)
first = run(fmu, vr, 230, 300)
fmu.setFMUstate(state)
replay = run(fmu, vr, 230, 300)
fmu.setFMUstate(fmu.deSerializeFMUstate(blob))
replay_blob = run(fmu, vr, 230, 300)
other, vr2 = instance(path, "second")
other.setFMUstate(other.deSerializeFMUstate(blob))
replay_other = run(other, vr2, 230, 300)
for f in (fmu, other):
    f.terminate(); f.freeInstance()
print(json.dumps({"first": first, "replay": replay, "blob": replay_blob, "other": replay_other}))
"""


@pytest.mark.parametrize("component", ["plant", "friction", "load", "controller"])
def test_rollback_replays_identically(robot_fmus, component):
    runs = run_child(ROLLBACK, robot_fmus[component], component)
    assert runs["replay"] == runs["first"]
    assert runs["blob"] == runs["first"]
    assert runs["other"] == runs["first"]
    assert len({tuple(row) for row in runs["first"]}) > 1  # the outputs changed over the replayed steps


# -- what the FMUs say about themselves -------------------------------------------------

def _model_description(path):
    with zipfile.ZipFile(path) as archive:
        return etree.fromstring(archive.read("modelDescription.xml"))


@pytest.mark.parametrize("component", ["plant", "friction", "load", "controller"])
def test_model_description_has_units_dependencies_and_capabilities(robot_fmus, component):
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(robot_fmus[component])) == []
    root = _model_description(robot_fmus[component])
    cosim = root.find("CoSimulation")
    for flag in ("canGetAndSetFMUstate", "canSerializeFMUstate", "canHandleVariableCommunicationStepSize"):
        assert cosim.get(flag) == "true"
    defined = {unit.get("name") for unit in root.iter("Unit")}
    reals = [v for v in root.iter("ScalarVariable") if v.find("Real") is not None]
    assert reals and all(v.find("Real").get("unit") in defined for v in reals)
    outputs = root.find("ModelStructure/Outputs")
    assert all(unknown.get("dependencies") == "" for unknown in outputs)  # no direct feedthrough


def test_plant_interface_and_mode_count_parameter(robot_fmus):
    root = _model_description(robot_fmus["plant"])
    by_name = {v.get("name"): v for v in root.iter("ScalarVariable")}
    outputs = [v.get("name") for v in root.iter("ScalarVariable") if v.get("causality") == "output"]
    assert outputs == ("s1 s2 alpha1 alpha2 qe1 v1 v2 dalpha1 dalpha2 dqe1 x_ee y_ee strain "
                       "enc_s1 enc_s2 enc_v1 enc_v2 gauge1 gauge2").split()
    assert set(ssv("robot.ssv")) | set(ssv("sensors.ssv")) | {"internal_step"} == {
        v.get("name") for v in root.iter("ScalarVariable") if v.get("causality") == "parameter"}
    assert by_name["n_modes"].get("variability") == "fixed"
    assert by_name["u1"].find("Real").get("unit") == "N"


NMODES_RUN = """
fmu, vr = instance(sys.argv[1], integers={"n_modes": int(sys.argv[2])}, exit=False)
# pythonfmu 0.7.0 cannot fail exitInitializationMode without raising into its
# wrapper (see flexlambda/cosim/fmu/slave.py): the failure shows at the first step.
try:
    fmu.exitInitializationMode()
    fmu.doStep(0.0, 1e-3)
    ok = True
except Exception:
    ok = False
print(json.dumps(ok))
"""


def test_plant_refuses_a_mode_count_beyond_the_kernel(robot_fmus):
    from flexlambda.robot.model import native

    assert run_child(NMODES_RUN, robot_fmus["plant"], native.load().lr_nmax() + 1) is False


def test_friction_initial_output_depends_on_velocity_only_at_initialization(robot_fmus):
    root = _model_description(robot_fmus["friction"])
    index = {v.get("name"): str(i + 1) for i, v in enumerate(root.iter("ScalarVariable"))}
    initial = {u.get("index"): u.get("dependencies").split() for u in root.find("ModelStructure/InitialUnknowns")}
    assert index["v1"] in initial[index["F_fric1"]] and index["v2"] not in initial[index["F_fric1"]]


def test_controller_ships_the_default_feedforward(robot_fmus):
    with zipfile.ZipFile(robot_fmus["controller"]) as archive:
        tables = [n for n in archive.namelist() if n.startswith("resources/feedforward/") and n.endswith(".npz")]
    assert len(tables) == 2


def test_packed_system_has_the_fmus_and_parameter_sets(robot_fmus):
    with zipfile.ZipFile(robot_fmus["ssp"]) as archive:
        names = set(archive.namelist())
    assert {"SystemStructure.ssd", "resources/LambdaRobot.fmu", "resources/Controller.fmu",
            "resources/robot.ssv", "resources/scenario_undisturbed.ssv"} <= names


# -- bad input -----------------------------------------------------------------------

def test_missing_fmu_source_is_one_line(tmp_path):
    with pytest.raises(UserError) as info:
        build_component_fmu(tmp_path / "Nope.py", [], tmp_path)
    assert "no such FMU source" in str(info.value) and "\n" not in str(info.value)


def test_broken_ssd_is_one_line(tmp_path, robot_build, monkeypatch):
    """build_all's check of the packed system against its FMUs. The FMUs are the session's (the same
    adapters, built from the project's parameter sets): what fails is the SSD, not a build."""
    from flexlambda.robot.fmus import build_command

    monkeypatch.setattr(build_command, "build_component_fmu",
                        lambda adapter, files, out_dir, *rest: robot_build / f"{adapter.stem}.fmu")
    ssp_dir = tmp_path / "ssp"
    ssp_dir.mkdir()
    for path in SSP.glob("*.ssv"):
        (ssp_dir / path.name).write_bytes(path.read_bytes())
    (ssp_dir / "LambdaRobot.ssd").write_text((SSP / "LambdaRobot.ssd").read_text().replace(
        'startConnector="F_fric1"', 'startConnector="F_friction1"'))
    with pytest.raises(UserError) as info:
        build_all(tmp_path / "out", ssp_dir=ssp_dir)
    assert "F_friction1" in str(info.value) and "\n" not in str(info.value)
