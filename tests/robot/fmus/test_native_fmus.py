"""The native FMUs (fmus/native/ over the kernel): the Python FMUs' twins in FMI 2.0 and FMI 3.0.

``flexlambda build`` writes them into OUT/native/ and OUT/fmi3/ with their
.ssp; here they come from the session's build (native_build, conftest.py). They compute
what the Python FMUs compute (the same kernel), need nothing but libc and
libm, run in a C host with an empty environment, and say at initialization
when a parameter would need the build's Python to apply.
"""
import re
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "cosim"))
sys.path.insert(0, str(Path(__file__).parent))

from c_host import CHost, extract

FMUS = ("LambdaRobot", "LuGreFriction", "EndEffectorLoad", "Controller")
FLAVOURS = {"native": ("2.0", "linux64"), "fmi3": ("3.0", "x86_64-linux")}
SCENARIOS = ("undisturbed", "friction", "ee_force", "combined")
CONTROLLERS = ("ff", "fl", "nlc", "nlc-dob", "nlc-mdob", "nlc-kf", "lq-kf")

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the native FMUs are built for Linux here")


def _archive(native_build, flavour: str) -> Path:
    return native_build / "LambdaRobot.ssp" if flavour == "python" else native_build / flavour / "LambdaRobot.ssp"


def _run(native_build, flavour, **options):
    from flexlambda.robot.study.cosim_profile import robot_cosimulate

    return robot_cosimulate(_archive(native_build, flavour), **options)


def _deviation(a, b) -> float:
    return float(np.max(np.hypot(a.column("x_ee") - b.column("x_ee"), a.column("y_ee") - b.column("y_ee"))))


@pytest.mark.parametrize("flavour", FLAVOURS)
@pytest.mark.parametrize("name", FMUS)
def test_each_native_fmu_is_a_source_fmu_linking_only_libc_and_libm(native_build, flavour, name):
    version, platform = FLAVOURS[flavour]
    with zipfile.ZipFile(native_build / flavour / f"{name}.fmu") as archive:
        names = archive.namelist()
        description = archive.read("modelDescription.xml").decode()
        build = archive.read("sources/buildDescription.xml").decode()
    assert f'fmiVersion="{version}"' in description
    binaries = [n for n in names if n.startswith("binaries/")]
    assert binaries == [f"binaries/{platform}/{name}.so"]  # exactly the platform built here
    for source in re.findall(r'SourceFile name="([^"]+)"', build):
        assert f"sources/{source}" in names
    assert '<Library name="m"' in build


@pytest.mark.parametrize("flavour", FLAVOURS)
def test_the_binaries_need_nothing_but_libc_and_libm(native_build, tmp_path, flavour):
    readelf = subprocess.run(["readelf", "--version"], capture_output=True, check=False)
    if readelf.returncode != 0:
        pytest.skip("no readelf")
    for name in FMUS:
        folder = extract(native_build / flavour / f"{name}.fmu", tmp_path / name)
        binary = next((folder / "binaries").glob("*/*.so"))
        dynamic = subprocess.run(["readelf", "-d", str(binary)], capture_output=True, text=True, check=True).stdout
        needed = sorted(re.findall(r"\(NEEDED\)\s+Shared library: \[([^\]]+)\]", dynamic))
        assert needed == ["libc.so.6", "libm.so.6"], (name, needed)


@pytest.mark.parametrize("flavour", FLAVOURS)
def test_the_native_systems_validate(native_build, flavour):
    from flexlambda.cosim.fmu.checks import check_path

    assert check_path(_archive(native_build, flavour)) == []


def test_native_and_fmi3_give_the_python_fmus_answer(native_build):
    """One short run of the default system per flavour (the 16 of the study: the slow test below)."""
    python, native, fmi3 = (_run(native_build, flavour, stop=0.1) for flavour in ("python", *FLAVOURS))
    assert len(native.column("x_ee")) == len(python.column("x_ee")) == 101
    assert _deviation(python, native) <= 1e-9
    assert _deviation(native, fmi3) <= 1e-12
    assert np.ptp(python.column("u1")) > 0  # the controller acted


@pytest.mark.slow
@pytest.mark.parametrize("scenario", SCENARIOS)
def test_every_scenario_and_controller_agrees_across_flavours(native_build, scenario):
    for controller in CONTROLLERS:
        runs = [_run(native_build, flavour, scenario=scenario, controller=controller)
                for flavour in ("python", *FLAVOURS)]
        assert _deviation(runs[0], runs[1]) <= 1e-9, controller
        assert _deviation(runs[1], runs[2]) <= 1e-12, controller


@pytest.mark.slow
@pytest.mark.parametrize("controller", ["nlc-kf", "lq-kf"])
def test_the_filtered_kinds_on_the_sensors_give_the_python_fmus_numbers_in_fmi_2_and_3(native_build, controller):
    """The combined task on the sensors: the native Controller runs the kind's filter and law (the kernel's
    block, as the Python FMU does) and every recorded column is the Python flavour's, bit for bit."""
    params = ["controller.measurement=sensors"]
    python, native, fmi3 = (_run(native_build, flavour, scenario="combined", controller=controller, params=params)
                            for flavour in ("python", *FLAVOURS))
    assert python.names == native.names == fmi3.names
    assert np.array_equal(python.data, native.data) and np.array_equal(python.data, fmi3.data)
    assert python.summary["completed"] and np.ptp(python.column("d_hat1")) > 0  # the filter estimated


@pytest.mark.slow
def test_parameters_the_study_sets_are_honoured(native_build):
    """Sensors instead of ideal measurement, the plant's cart mass, the drive limit, a gain."""
    params = ["controller.measurement=sensors", "plant.m_cart1=3.3", "controller.u_max=100",
              "controller.KP_1_1=9000", "friction.Fc=10"]
    python, native = (_run(native_build, flavour, params=params, stop=0.3, scenario="combined")
                      for flavour in ("python", "native"))
    assert _deviation(python, native) <= 1e-9


@pytest.mark.parametrize("controller, param, message", [
    (None, "plant.m_ee=0.25", r"m_ee = 0.25.*computed for m_ee = 0.2.*rebuild"),
    ("lq-kf", "controller.lq_design_mass_factor=0.9", r"lq_design_mass_factor = 0.9.*computed for .*rebuild")])
def test_a_parameter_that_needs_a_rebuild_fails_at_initialization(native_build, tmp_path, controller, param, message):
    from flexlambda.cosim.errors import UserError

    with pytest.raises(UserError, match=message):
        _run(native_build, "native", controller=controller, params=[param], stop=0.01, out=tmp_path)


@pytest.fixture(scope="module")
def hosts(tmp_path_factory):
    folder = tmp_path_factory.mktemp("c_hosts")
    fmi2 = CHost.compile(folder)
    source = Path(__file__).resolve().parents[2] / "data" / "c_host" / "fmi3_host.c"
    subprocess.run(["cc", "-O1", "-std=c99", "-o", str(folder / "fmi3_host"), str(source), "-ldl"], check=True,
                   capture_output=True, timeout=120)
    return {"native": fmi2, "fmi3": CHost(folder / "fmi3_host")}


@pytest.mark.parametrize("flavour", FLAVOURS)
@pytest.mark.parametrize("name", FMUS)
def test_a_c_host_with_an_empty_environment_runs_each_native_fmu(native_build, hosts, tmp_path, flavour, name):
    """env -i: no PYTHONHOME, no PATH, nothing; the resources given as the host spells them
    (FMI 2.0: a file:// URI, here with Ecos' extra slashes; FMI 3.0: a plain path)."""
    _, platform = FLAVOURS[flavour]
    folder = extract(native_build / flavour / f"{name}.fmu", tmp_path / name)
    description = (folder / "modelDescription.xml").read_text()
    token = re.search(r'(?:guid|instantiationToken)="([^"]+)"', description).group(1)
    resources = "file:///" + (folder / "resources").as_uri()[len("file:"):] if flavour == "native" \
        else str(folder / "resources") + "/"
    vrs = [int(vr) for vr in re.findall(r'valueReference="(\d+)" causality="output"', description)][:3]
    steps = 0 if name == "Controller" else 200  # the Controller alone would see the robot nowhere
    result = subprocess.run([str(hosts[flavour].executable), str(folder / "binaries" / platform / f"{name}.so"),
                             resources, token, str(steps), "0.001", *map(str, vrs)],
                            env={}, capture_output=True, text=True, timeout=60, check=False)
    assert result.returncode == 0, result.stdout[-800:] + result.stderr[-800:]
    assert "host: done" in result.stdout
    values = [float(v) for v in re.findall(r"^y \d+ (\S+)$", result.stdout, re.MULTILINE)]
    assert len(values) == len(vrs) and all(np.isfinite(values))


RUNS = 20  # consecutive host processes per tool, each must exit 0


@pytest.mark.slow
def test_libcosim_exits_cleanly_20_of_20_times(native_build):
    pytest.importorskip("libcosimpy")
    from libcosim_child import run_libcosim

    runs = [run_libcosim(_archive(native_build, "native"), step=1e-3, stop=0.02, record=["plant.x_ee"])
            for _ in range(RUNS)]
    assert [r.returncode for r in runs] == [0] * RUNS, runs[0].stderr[-1000:]
    assert all(len(r.series["plant.x_ee"]) == 20 for r in runs)


@pytest.mark.slow
@pytest.mark.parametrize("flavour", ["python", *FLAVOURS])
def test_ecos_exits_cleanly_20_of_20_times(native_build, flavour):
    from ecos_child import run_ecos
    from test_tool_archives import _ecos_available

    if _ecos_available():
        pytest.skip(_ecos_available())
    runs = [run_ecos(_archive(native_build, flavour), step=1e-3, steps=20, parameter_set=None, record=["plant::x_ee"])
            for _ in range(RUNS)]
    assert [status for status, _, _ in runs] == [0] * RUNS, runs[0][1][-1000:]
    assert all(series and len(series["plant::x_ee"]) == 21 for _, _, series in runs)


@pytest.mark.slow  # a fmutool process per FMU: 3-6 s a flavour
@pytest.mark.parametrize("flavour", FLAVOURS)
def test_fmu_manipulation_toolboxs_checker_finds_nothing(native_build, flavour):
    import shutil

    fmutool = shutil.which("fmutool", path=str(Path(sys.executable).parent))
    if fmutool is None:
        pytest.skip("fmu-manipulation-toolbox (fmutool) is not installed")
    version = FLAVOURS[flavour][0][0]
    for name in FMUS:
        checked = subprocess.run([fmutool, "-input", str(native_build / flavour / f"{name}.fmu"), "-check"],
                                 capture_output=True, text=True, timeout=120, check=False)
        report = checked.stdout + checked.stderr
        assert checked.returncode == 0 and f"compliant with FMI-{version}.0" in report, (name, report[-800:])
        assert f"No semantic error against the FMI-{version} standard" in report, (name, report[-800:])


@pytest.mark.slow
def test_rolled_back_states_replay_alike(native_build):
    """Iterative coupling rolls every FMU back at each iteration (get/set FMU state)."""
    from flexlambda.cosim.master.algorithms import coupling

    python, native, fmi3 = (_run(native_build, flavour, algorithm=coupling("iterative", tolerance=1e-6), stop=0.05)
                            for flavour in ("python", *FLAVOURS))
    assert len(native.column("x_ee")) == 51
    assert _deviation(python, native) <= 1e-9 and _deviation(native, fmi3) <= 1e-12
