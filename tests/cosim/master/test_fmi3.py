"""The master on FMI 3.0 co-simulation FMUs: C source FMUs in tests/data/c_fmus3, alone and mixed with FMI 2.0 ones.

The FMI 3.0 runtime (c_fmus3/common/fmu3_common.h) refuses what the FMI 3.0
state machine forbids, so these runs also check that the master calls the
FMUs in the order and modes FMI 3.0 requires.
"""
import hashlib
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from flexlambda.cosim.command_line import main
from flexlambda.cosim.master.algorithms import gauss_seidel_order
from flexlambda.cosim.master.fmu_component import LocalFMU
from flexlambda.cosim.master.run import cosimulate
from flexlambda.cosim.master.system import build_system
from flexlambda.cosim.fmu.archive import zip_folder
from flexlambda.cosim.ssp import read_system

from cosim_ssd import MASS, SPRING, write_ssd
from test_master import against_the_analytic_solution

C_FMUS3 = Path(__file__).resolve().parents[2] / "data" / "c_fmus3"
SOURCES = {"Mass": "mass3.c", "SpringDamper": "spring_damper3.c"}


def _sources(model: str) -> list[Path]:
    folder = C_FMUS3 / model
    return [folder / "modelDescription.xml", folder / "buildDescription.xml", folder / SOURCES[model],
            C_FMUS3 / "common" / "fmu3_common.h"]


def _build(model: str, out: Path) -> Path:
    """A source FMU laid out per FMI 3.0 (sources/buildDescription.xml), compiled with fmpy's builder."""
    from fmpy.build import build_platform_binary

    description, build_description, source, header = _sources(model)
    unzip = out.with_suffix(".src")
    shutil.rmtree(unzip, ignore_errors=True)
    (unzip / "sources").mkdir(parents=True)
    shutil.copy(description, unzip)
    for file in (build_description, source, header):
        shutil.copy(file, unzip / "sources")
    build_platform_binary(unzip, build_dir=None)
    zip_folder(unzip, out)
    shutil.rmtree(unzip)
    return out


@pytest.fixture(scope="session")
def fmi3_fmu(request):
    """model -> path of the compiled FMI 3.0 FMU, rebuilt only when its sources change."""
    cache = Path(request.config.cache.mkdir("flexlambda_c_fmus3"))

    def get(model: str) -> Path:
        digest = hashlib.sha1(b"".join(file.read_bytes() for file in _sources(model))).hexdigest()[:12]
        out = cache / f"{model}-{digest}.fmu"
        if not out.exists():
            _build(model, out.with_suffix(".tmp.fmu")).rename(out)
        return out
    return get


def mass_spring_mass(directory: Path, mass_fmu: Path, spring_fmu: Path, k=4.0, d=0.0, x1=1.0,
                     stop=1.0) -> Path:
    """mass1 -- spring -- mass2 as in test_master.two_masses, with the FMUs given."""
    return write_ssd(directory, {
        "mass1": (mass_fmu, MASS, {"x0": x1}),
        "mass2": (mass_fmu, MASS, {}),
        "spring": (spring_fmu, SPRING, {"k": k, "d": d}),
    }, [("mass1.x", "spring.x1"), ("mass1.v", "spring.v1"), ("mass2.x", "spring.x2"),
        ("mass2.v", "spring.v2"), ("spring.F1", "mass1.F"), ("spring.F2", "mass2.F")], stop=stop)


@pytest.fixture
def mixed(tmp_path, fmi3_fmu, c_fmu):
    """Two FMI 3.0 masses on the FMI 2.0 spring-damper."""
    return mass_spring_mass(tmp_path / "mixed", fmi3_fmu("Mass"), c_fmu("SpringDamper"))


def test_the_fmus_are_valid_fmi3(fmi3_fmu):
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu

    for model in SOURCES:
        fmu = fmi3_fmu(model)
        assert validate_fmu(str(fmu)) == [], model
        md = read_model_description(str(fmu), validate=True)
        assert md.fmiVersion == "3.0" and md.coSimulation.canGetAndSetFMUstate


def test_interface_read_from_fmi3(fmi3_fmu):
    mass = LocalFMU("mass", fmi3_fmu("Mass"))
    assert mass.capabilities.fmi_version == "3.0"
    assert mass.capabilities.can_get_and_set_state and mass.capabilities.can_serialize_state
    assert {n: (v.type, v.causality, v.unit) for n, v in mass.variables.items() if n in ("F", "x", "v")} == {
        "F": ("Real", "input", "N"), "x": ("Real", "output", "m"), "v": ("Real", "output", "m/s")}
    assert mass.capabilities.output_dependencies == {"x": [], "v": []}
    spring = LocalFMU("spring", fmi3_fmu("SpringDamper"))
    assert spring.capabilities.output_dependencies["F1"] == ["x1", "v1", "x2", "v2"]


def test_gauss_seidel_order_comes_from_the_fmi3_dependencies(tmp_path, fmi3_fmu, c_fmu):
    # The spring comes first in the SSD: only the masses' declared dependencies="" (no
    # feedthrough) put them before it; undeclared dependencies would keep the SSD order.
    ssd = write_ssd(tmp_path / "sys", {
        "spring": (c_fmu("SpringDamper"), SPRING, {"k": 4.0}),
        "mass1": (fmi3_fmu("Mass"), MASS, {"x0": 1.0}),
        "mass2": (fmi3_fmu("Mass"), MASS, {}),
    }, [("mass1.x", "spring.x1"), ("mass1.v", "spring.v1"), ("mass2.x", "spring.x2"),
        ("mass2.v", "spring.v2"), ("spring.F1", "mass1.F"), ("spring.F2", "mass2.F")])
    spec = read_system(ssd)
    try:
        assert gauss_seidel_order(build_system(spec)) == ["mass1", "mass2", "spring"]
    finally:
        spec.close()


@pytest.mark.slow
def test_mixed_fmi2_fmi3_system_matches_the_analytic_solution(mixed, tmp_path, c_fmu):
    fmi2_only = mass_spring_mass(tmp_path / "fmi2", c_fmu("Mass"), c_fmu("SpringDamper"))
    for algorithm, (result, _) in against_the_analytic_solution(mixed).items():
        # the FMI 3.0 mass computes what the FMI 2.0 one does: the same run to the last bit (over its
        # first half second: the same steps from the same states, the rest adds no path)
        reference = cosimulate(fmi2_only, step=2.5e-4, stop=0.5, algorithm=algorithm)
        assert result.names == reference.names and len(reference.data) == 2001
        assert np.array_equal(result.data[:2001], reference.data), algorithm
        if algorithm == "iterative":
            # every step was redone at least once from the FMUs' states saved by fmi3GetFMUState
            assert result.summary["iterations_total"] >= 2 * result.summary["steps"]


def test_all_fmi3_system_with_multirate(tmp_path, fmi3_fmu, c_fmu):
    ssd = mass_spring_mass(tmp_path / "fmi3", fmi3_fmu("Mass"), fmi3_fmu("SpringDamper"), d=0.5)
    fmi2_only = mass_spring_mass(tmp_path / "fmi2", c_fmu("Mass"), c_fmu("SpringDamper"), d=0.5)
    for algorithm, multiples in (("jacobi", None), ("gauss-seidel", ["mass2=4"]), ("iterative", None)):
        result = cosimulate(ssd, step=1e-3, stop=1.0, algorithm=algorithm, multiples=multiples)
        reference = cosimulate(fmi2_only, step=1e-3, stop=1.0, algorithm=algorithm, multiples=multiples)
        assert np.array_equal(result.data, reference.data), algorithm
        if multiples:
            timing = result.summary["timing"]
            assert timing["mass1"]["calls"] == 1000 and timing["mass2"]["calls"] == 250


def test_fmi3_state_rollback_and_serialization(fmi3_fmu):
    mass = LocalFMU("mass", fmi3_fmu("Mass"))
    vr = {name: v.value_reference for name, v in mass.variables.items()}
    mass.instantiate()
    try:
        mass.set_real([vr["x0"], vr["v0"]], [0.5, 1.0])
        mass.setup_experiment(0.0, 1.0)
        mass.enter_initialization_mode()
        mass.exit_initialization_mode()
        assert mass.get_real([vr["x"], vr["v"]]) == [0.5, 1.0]
        mass.set_real([vr["F"]], [2.0])
        mass.do_step(0.0, 0.1)
        saved = mass.get_state()
        data = mass.serialize_state(saved)
        after_one = mass.get_real([vr["time"], vr["x"], vr["v"]])
        assert after_one == pytest.approx([0.1, 0.5 + 0.1 + 0.01, 1.2])
        mass.do_step(0.1, 0.1)
        mass.set_state(saved)  # back to t = 0.1, not before the last noSetFMUStatePriorToCurrentPoint
        assert mass.get_real([vr["time"], vr["x"], vr["v"]]) == after_one
        mass.do_step(0.1, 0.1)
        twice = mass.get_real([vr["time"], vr["x"], vr["v"]])
        restored = mass.deserialize_state(data)
        mass.set_state(restored)
        assert mass.get_real([vr["time"], vr["x"], vr["v"]]) == after_one
        mass.do_step(0.1, 0.1)
        assert mass.get_real([vr["time"], vr["x"], vr["v"]]) == twice
        mass.free_state(saved)
        mass.free_state(restored)
        mass.terminate()
    finally:
        mass.free()


def test_fmi3_refusal_reaches_the_error_with_the_fmus_reason(fmi3_fmu):
    from flexlambda.cosim.master.component import ComponentError

    mass = LocalFMU("mass", fmi3_fmu("Mass"))
    integration = mass.variables["integration"].value_reference
    mass.instantiate()
    try:
        mass.set_integer([integration], [2])
        mass.setup_experiment(0.0)
        mass.enter_initialization_mode()
        mass.exit_initialization_mode()
        assert mass.get_integer([integration]) == [2]
        with pytest.raises(ComponentError, match=r"mass: setReal .*status error.*is not settable \(an output\)"):
            mass.set_real([mass.variables["x"].value_reference], [1.0])
    finally:
        mass.free()


def test_fmi3_error_mid_run_keeps_the_rows_so_far(mixed, tmp_path, capsys):
    out = tmp_path / "o"
    status = main(["run", "--ssp", str(mixed), "--step", "0.01", "--stop", "1", "--param", "mass2.fail_at=0.5",
                   "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert status != 0 and "\n" not in err
    assert "mass2" in err and "doStep" in err and "status error" in err and "fail_at reached" in err
    data = np.loadtxt(out / "result.csv", delimiter=",", skiprows=1)
    assert data[-1, 0] == pytest.approx(0.5) and len(data) == 51
    summary = json.loads((out / "summary.json").read_text())
    assert summary["steps"] == 50 and "fail_at reached" in summary["error"]


def test_fmi3_request_to_terminate_ends_the_run(mixed, tmp_path, capsys):
    out = tmp_path / "o"
    status = main(["run", "--ssp", str(mixed), "--step", "0.01", "--stop", "1", "--algorithm", "jacobi",
                   "--param", "mass1.terminate_at=0.25", "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert status != 0 and "\n" not in err and "mass1" in err and "asked to terminate" in err
    data = np.loadtxt(out / "result.csv", delimiter=",", skiprows=1)
    assert data[-1, 0] == pytest.approx(0.24) and len(data) == 25


def euler_two_masses(k, d, x1, h, steps):
    """What Gauss-Seidel over (mass1, mass2, spring) computes with explicit-Euler masses."""
    x = np.array([x1, 0.0])
    v = np.zeros(2)
    rows = [x[0]]
    f = -k * (x[0] - x[1]) - d * (v[0] - v[1])
    for _ in range(steps):
        a = np.array([f, -f]) / 1.0
        x = x + v * h
        v = v + a * h
        f = -k * (x[0] - x[1]) - d * (v[0] - v[1])
        rows.append(x[0])
    return np.array(rows)


def test_fmi3_enumeration_parameter(mixed):
    # FMI 3.0 enumerations are Int64 variables: set through fmi3SetInt64, not fmi3SetInt32
    exact = cosimulate(mixed, step=1e-2, stop=1.0, algorithm="gauss-seidel")
    euler = cosimulate(mixed, step=1e-2, stop=1.0, algorithm="gauss-seidel",
                       params=["mass1.integration=2", "mass2.integration=2"])
    assert np.allclose(euler.column("mass1.x"), euler_two_masses(4.0, 0.0, 1.0, 1e-2, 100), rtol=0, atol=1e-12)
    assert not np.allclose(euler.column("mass1.x"), exact.column("mass1.x"), rtol=0, atol=1e-3)


def test_fmi3_fmu_replaces_an_fmi2_component(tmp_path, fmi3_fmu, c_fmu, capsys):
    ssd = mass_spring_mass(tmp_path / "fmi2", c_fmu("Mass"), c_fmu("SpringDamper"), d=0.5)
    original = cosimulate(ssd, step=1e-3, stop=0.2, algorithm="iterative")
    replaced = cosimulate(ssd, step=1e-3, stop=0.2, algorithm="iterative",
                          replace={"spring": str(fmi3_fmu("SpringDamper")), "mass2": str(fmi3_fmu("Mass"))})
    assert np.array_equal(original.data, replaced.data)
    # the compatibility check reads the FMI 3.0 interface: the mass has none of the spring's connectors
    status = main(["run", "--ssp", str(ssd), "--stop", "0.01", "--replace", f"spring={fmi3_fmu('Mass')}",
                   "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip()
    assert status != 0 and "\n" not in err and "no input 'x1'" in err and "no output 'F2'" in err
