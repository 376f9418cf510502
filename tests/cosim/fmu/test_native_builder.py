"""The core's native builder (cosim/fmu/native_builder.py) on a toy block: FMI 2.0 and 3.0 from one
variable table, over the shells of fmus/native/, run with fmpy."""
import re
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from flexlambda.cosim.errors import UserError
from flexlambda.cosim.fmu.native_builder import NativeFmu, NativeVariable, build_native_fmu, has_compiler

ROOT = Path(__file__).resolve().parents[3]
SHELLS = ROOT / "fmus" / "native"
BLOCK = ROOT / "tests" / "data" / "native_block" / "block_integrator.c"

pytestmark = [pytest.mark.skipif(not has_compiler(), reason="no C compiler"),
              pytest.mark.skipif(not sys.platform.startswith("linux"), reason="built and checked on Linux")]

VARIABLES = [
    NativeVariable("k", "Real", "parameter", 2.0, "1/s"),
    NativeVariable("x0", "Real", "parameter", 1.0, "m"),
    NativeVariable("on", "Boolean", "parameter", True),
    NativeVariable("mode", "String", "parameter", "reset"),
    NativeVariable("u", "Real", "input", 0.0, "m"),
    NativeVariable("y", "Real", "output", None, "m", "the integral"),
    NativeVariable("count", "Integer", "output"),
]


def spec(fmi_version: str) -> NativeFmu:
    shell = "fmi3_shell.c" if fmi_version == "3.0" else "fmi2_shell.c"
    return NativeFmu("Integrator", "toy integrator", VARIABLES, sources=[SHELLS / shell, SHELLS / "shell_core.c", BLOCK],
                     headers=[SHELLS / "block.h", SHELLS / "shell_core.h"], resources={"note.txt": b"resource\n"},
                     output_dependencies={"y": [], "count": []}, initial_dependencies={"y": ["x0", "mode"]})


@pytest.fixture(scope="module", params=["2.0", "3.0"])
def fmu(request, tmp_path_factory):
    return request.param, build_native_fmu(spec(request.param), tmp_path_factory.mktemp(request.param), request.param)


def test_the_fmu_validates_and_holds_its_sources(fmu):
    from fmpy.validation import validate_fmu

    version, path = fmu
    assert validate_fmu(str(path)) == []
    with zipfile.ZipFile(path) as archive:
        names = set(archive.namelist())
        description = archive.read("modelDescription.xml").decode()
    assert {"sources/buildDescription.xml", "sources/block_variables.h", "sources/block_variables.c",
            "sources/block_integrator.c", "resources/note.txt"} <= names
    assert [n for n in names if n.startswith("binaries/")] == \
        [f"binaries/{'x86_64-linux' if version == '3.0' else 'linux64'}/Integrator.so"]
    assert f'fmiVersion="{version}"' in description and 'unit="m"' in description
    if version == "3.0":
        assert re.search(r'<Float64 name="time" valueReference="7" causality="independent"', description)


def test_the_binary_links_libc_and_at_most_libm(fmu, tmp_path):
    """(The toy needs no libm: the linker then leaves it out.)"""
    _, path = fmu
    with zipfile.ZipFile(path) as archive:
        binary = next(n for n in archive.namelist() if n.endswith(".so"))
        archive.extract(binary, tmp_path)
    dynamic = subprocess.run(["readelf", "-d", str(tmp_path / binary)], capture_output=True, text=True).stdout
    needed = set(re.findall(r"Shared library: \[([^\]]+)\]", dynamic))
    assert "libc.so.6" in needed and needed <= {"libc.so.6", "libm.so.6"}


def test_it_steps_with_its_parameters_and_start_values(fmu):
    from fmpy import simulate_fmu

    _, path = fmu
    result = simulate_fmu(str(path), stop_time=1.0, step_size=0.25, output_interval=0.25,
                          start_values={"u": 3.0, "k": 0.5, "mode": "reset"}, output=["y", "count"])
    assert result["y"][-1] == pytest.approx(1.0 + 0.5 * 3.0 * 1.0, rel=1e-15)
    assert result["count"][-1] == 4
    frozen = simulate_fmu(str(path), stop_time=1.0, step_size=0.25, start_values={"u": 3.0, "on": False,
                                                                                  "mode": "keep"}, output=["y"])
    assert frozen["y"][-1] == 0.0


def _slave(version, path, folder):
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    from fmpy.fmi3 import FMU3Slave

    md = read_model_description(str(path))
    slave = (FMU3Slave if version == "3.0" else FMU2Slave)(guid=md.guid, unzipDirectory=extract(str(path), str(folder)),
                                                           modelIdentifier="Integrator", instanceName="i")
    return slave, {v.name: v.valueReference for v in md.modelVariables}


def test_a_bad_parameter_fails_initialization_with_its_line(fmu, tmp_path):
    """Through our master, which reads the FMU's log (a Python logger given to fmpy's simulate_fmu would
    stay registered in fmpy's log proxy after the test, for the next FMU of the process to call)."""
    from cosim_ssd import write_ssd

    from flexlambda.cosim.master.run import cosimulate

    _, path = fmu
    ssd = write_ssd(tmp_path / "sys", {"g": (path, [("u", "input", None), ("y", "output", None)], {})}, [])
    with pytest.raises(UserError, match="mode must be reset or keep, not 'sideways'"):
        cosimulate(ssd, step=0.1, stop=0.2, params=["g.mode=sideways"])


def test_a_rolled_back_state_replays_the_same_steps(fmu, tmp_path):
    version, path = fmu
    slave, vr = _slave(version, path, tmp_path / "x")
    slave.instantiate()
    if version == "3.0":
        slave.enterInitializationMode(startTime=0.0)
    else:
        slave.setupExperiment(startTime=0.0)
        slave.enterInitializationMode()
    slave.exitInitializationMode()
    get = slave.getFloat64 if version == "3.0" else slave.getReal
    set_ = slave.setFloat64 if version == "3.0" else slave.setReal

    def run(n, t0):
        out = []
        for i in range(n):
            set_([vr["u"]], [float(i + 1)])
            slave.doStep(t0 + 0.1 * i, 0.1)
            out.append(get([vr["y"]])[0])
        return out

    run(3, 0.0)
    state = slave.getFMUState() if version == "3.0" else slave.getFMUstate()
    blob = slave.serializeFMUState(state)  # fmpy spells both versions' so
    first = run(4, 0.3)
    (slave.setFMUState if version == "3.0" else slave.setFMUstate)(slave.deserializeFMUState(blob))
    assert run(4, 0.3) == first
    slave.terminate()
    slave.freeInstance()
    slave.freeLibrary()


def test_a_table_the_c_side_cannot_hold_is_refused(tmp_path):
    bad = NativeFmu("Bad", "", [NativeVariable("time", "Real", "input", 0.0)], sources=[BLOCK])
    with pytest.raises(UserError, match="identifier"):
        build_native_fmu(bad, tmp_path)
    missing = NativeFmu("Bad", "", [NativeVariable("u", "Real", "input")], sources=[BLOCK])
    with pytest.raises(UserError, match="start value"):
        build_native_fmu(missing, tmp_path)
