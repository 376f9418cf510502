"""Third-party masters choose a scenario and a controller through the one-binding archives.

libcosim applies only the first ParameterBinding of a component and none at
system level; Ecos none unless a parameter set is named at initialization.
``pack_tool_archives`` (``flexlambda build`` writes them to build/tools/)
puts every value of a component in its one binding, so both run
``flexlambda run --scenario friction --controller C --algorithm jacobi``: the
same FMUs fed the same values (both step every component on the values of the
previous exchange), equal to round-off. Not the defaults: the default system
(combined, nlc-dob) differs from these by millimetres to decimetres. Each
test runs the Python FMUs' archives and the native FMI 2.0 twins' (OUT/native/
tools/, against the same run of the Python FMUs: they compute alike).
"""
import ctypes.util
import importlib.util
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))

from ecos_child import run_ecos
from libcosim_child import run_libcosim

STEP, STOP = 1e-3, 0.9
STEPS = round(STOP / STEP)
AGREE = 1e-9  # [m]
CONTROLLERS = ("ff", "nlc-dob")


FLAVOURS = ("python", "native", "fmi3")  # the folder of each under the build: OUT/, OUT/native/, OUT/fmi3/


def flavour_dir(robot_build, flavour: str):
    return robot_build if flavour == "python" else robot_build / flavour


# The Python FMUs' archives start an interpreter's worth of FMUs in each tool (1-2 s a run): the fast
# loop runs the native twins' archives, packed by the same code.
@pytest.fixture(scope="module", params=[pytest.param(f, marks=pytest.mark.slow) if f == "python" else f
                                        for f in FLAVOURS])
def flavour(request):
    return request.param


@pytest.fixture(scope="module")
def archives(native_build, flavour, tmp_path_factory):
    from flexlambda.robot.fmus.build_command import pack_tool_archives

    out = tmp_path_factory.mktemp(f"tool_archives_{flavour}")
    written = pack_tool_archives(flavour_dir(native_build, flavour) / "LambdaRobot.ssp", out, scenarios=["friction"],
                                 controllers=list(CONTROLLERS))
    return dict(zip(CONTROLLERS, written))


@pytest.fixture(scope="module")
def ours(robot_build):
    from flexlambda.robot.study.cosim_profile import robot_cosimulate

    runs = {}
    for controller in (*CONTROLLERS, None):
        result = robot_cosimulate(robot_build / "LambdaRobot.ssp", scenario="friction" if controller else None,
                            controller=controller, step=STEP, stop=STOP, algorithm="jacobi")
        runs[controller] = result.column("x_ee"), result.column("y_ee")
    return runs


def _deviation(x, y, path) -> float:
    n = len(x)
    return float(np.max(np.hypot(np.asarray(x) - path[0][:n], np.asarray(y) - path[1][:n])))


def test_each_component_has_one_binding_with_every_value(archives):
    import zipfile

    from lxml import etree

    from flexlambda.cosim.fmu.checks import check_path

    assert check_path(archives["ff"]) == []  # what `flexlambda validate` finds: nothing

    with zipfile.ZipFile(archives["ff"]) as archive:
        ssd = etree.fromstring(archive.read("SystemStructure.ssd"))
        ns = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription"}
        for component in ssd.iterfind(".//ssd:Component", ns):
            assert len(component.findall("ssd:ParameterBindings/ssd:ParameterBinding", ns)) == 1
        assert ssd.find("ssd:System/ssd:ParameterBindings", ns) is None
        controller = archive.read("resources/controller.parameters.ssv").decode()
        friction = archive.read("resources/friction.parameters.ssv").decode()
    assert 'name="friction_ff"' in controller and '<ssv:String value="ff"/>' in controller
    assert '<ssv:Parameter name="KP_1_1">' in controller  # gains.ssv, the controller's third binding
    assert '<ssv:Parameter name="enabled">\n      <ssv:Boolean value="true"/>' in friction  # the scenario


def test_without_any_binding_the_fmus_start_values_are_the_defaults(native_build, flavour):
    """A tool that applies none (fmu-manipulation-toolbox's container) runs the default system."""
    import fmpy

    from flexlambda.cosim.fmu.ssp_single_binding import merged_parameters
    from flexlambda.cosim.ssp import read_system

    with read_system(flavour_dir(native_build, flavour) / "LambdaRobot.ssp") as spec:
        merged = merged_parameters(spec)
        for name, component in spec.components.items():
            starts = {v.name: v.start for v in fmpy.read_model_description(component.source).modelVariables}
            for variable, value in merged[name].items():
                start = starts[variable]
                if isinstance(value, bool):
                    assert start == ("true" if value else "false"), (name, variable)
                elif isinstance(value, str):
                    assert start == value, (name, variable)
                else:
                    assert float(start) == pytest.approx(value, rel=1e-15), (name, variable)


@pytest.mark.skipif(importlib.util.find_spec("libcosimpy") is None, reason="libcosimpy is not installed")
@pytest.mark.parametrize("controller", CONTROLLERS)
def test_libcosim_reproduces_flexlambda_run(flavour, archives, ours, controller):
    if flavour == "fmi3":
        pytest.skip("libcosim (libcosimpy 0.x) loads FMI 2.0 FMUs only")
    run = run_libcosim(archives[controller], step=STEP, stop=STOP, record=["plant.x_ee", "plant.y_ee"])
    assert run.returncode == 0, run.stderr[-2000:]
    found = _deviation(run.series["plant.x_ee"], run.series["plant.y_ee"], ours[controller])
    default = _deviation(run.series["plant.x_ee"], run.series["plant.y_ee"], ours[None])
    print(f"\nlibcosim, friction x {controller}: {found:.3g} m from flexlambda run (default system: {default:.3g} m)")
    assert found <= AGREE < default


def _ecos_available() -> str | None:
    try:
        import ecospy  # noqa: F401
    except ImportError as exc:
        return f"ecospy not installed ({exc})"
    except OSError as exc:
        return f"ecospy cannot load its library ({exc}); install libtbb12"
    if ctypes.util.find_library("tbb") is None:
        return "no libtbb (apt-get install -y libtbb12)"
    return None


@pytest.mark.skipif(_ecos_available() is not None, reason=str(_ecos_available()))
@pytest.mark.parametrize("controller", CONTROLLERS)
def test_ecos_reproduces_flexlambda_run(archives, ours, controller):
    status, stderr, series = run_ecos(archives[controller], step=STEP, steps=STEPS,
                                      parameter_set=f"friction_{controller}", record=["plant::x_ee", "plant::y_ee"])
    assert status == 0 and series is not None, stderr[-2000:]
    assert len(series["plant::x_ee"]) == STEPS + 1
    found = _deviation(series["plant::x_ee"], series["plant::y_ee"], ours[controller])
    default = _deviation(series["plant::x_ee"], series["plant::y_ee"], ours[None])
    print(f"\nEcos, friction x {controller}: {found:.3g} m from flexlambda run (default system: {default:.3g} m)")
    assert found <= AGREE < default


_CONTAINER_RUN = r'''
import json, sys
import fmpy
result = fmpy.simulate_fmu(sys.argv[1], stop_time=float(sys.argv[2]), step_size=float(sys.argv[3]),
                           output_interval=float(sys.argv[3]), output=["plant.x_ee", "plant.y_ee"])
print(json.dumps({"x": result["plant.x_ee"].tolist(), "y": result["plant.y_ee"].tolist()}))
'''


@pytest.mark.skipif(shutil.which("fmucontainer", path=str(Path(sys.executable).parent)) is None,
                    reason="fmu-manipulation-toolbox (fmucontainer) is not installed")
@pytest.mark.slow
@pytest.mark.parametrize("controller", CONTROLLERS)
def test_the_fmu_container_reproduces_flexlambda_run(native_build, flavour, archives, ours, tmp_path, controller):
    """fmu-manipulation-toolbox's container, built from the .json beside each archive: the values as
    start values (given the .ssp, it wires the FMUs but applies no binding and exposes no output)."""
    import json
    import subprocess

    if flavour == "fmi3":
        pytest.skip("fmu-manipulation-toolbox's container nests FMI 2.0 FMUs")
    work = tmp_path / "fmus"
    work.mkdir()
    for fmu in flavour_dir(native_build, flavour).glob("*.fmu"):
        (work / fmu.name).symlink_to(fmu)
    source = json.loads(archives[controller].with_suffix(".json").read_text())
    assert source["name"] == f"tools/{archives[controller].stem}.fmu"
    (work / "tools").mkdir()
    description = f"tools/{archives[controller].stem}.json"
    (work / description).write_text(json.dumps(source))
    built = work / source["name"]
    fmucontainer = Path(sys.executable).parent / "fmucontainer"
    made = subprocess.run([str(fmucontainer), "-container", description, "-fmu-directory", str(work)],
                          capture_output=True, text=True, timeout=300, check=False)
    assert made.returncode == 0 and built.is_file(), made.stdout[-2000:] + made.stderr[-2000:]
    run = subprocess.run([sys.executable, "-c", _CONTAINER_RUN, str(built), str(STOP), str(STEP)],
                         capture_output=True, text=True, timeout=600, check=False)
    assert run.returncode == 0, run.stderr[-2000:]
    series = json.loads(run.stdout.strip().splitlines()[-1])
    found = _deviation(series["x"], series["y"], ours[controller])
    default = _deviation(series["x"], series["y"], ours[None])
    print(f"\nFMU container, friction x {controller}: {found:.3g} m from flexlambda run (default: {default:.3g} m)")
    assert found <= AGREE < default
