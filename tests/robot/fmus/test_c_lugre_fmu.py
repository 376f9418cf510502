"""The C LuGre friction FMU: valid, the same numbers as the Python LuGre, exact rollback."""
import math
import shutil
from pathlib import Path

import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from fmpy.model_description import read_build_description
from fmpy.validation import validate_fmu

from flexlambda.robot.fmus.c_lugre import build_c_lugre_fmu, default_source_dir
from flexlambda.robot.model.friction import LuGre, LuGreParameters
from flexlambda.robot.parameters import project_ssp_dir
from flexlambda.cosim.ssp.reader import read_parameter_set

DEFAULTS = dict(sigma0=1e5, sigma1=300.0, sigma2=15.0, Fc=8.0, Fs=12.0, vs=0.01)  # the FMU's start values


@pytest.fixture(scope="module")
def fmu(c_lugre_fmu) -> Path:
    return c_lugre_fmu


@pytest.fixture(scope="module")
def unzipped(fmu, tmp_path_factory):
    directory = extract(str(fmu), unzipdir=str(tmp_path_factory.mktemp("lugre")))
    yield directory
    shutil.rmtree(directory, ignore_errors=True)


class Friction:
    """The FMU instantiated and initialized, addressed by variable name."""

    def __init__(self, unzipdir, parameters=None, enabled=True):
        md = read_model_description(unzipdir)
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.slave = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
                               modelIdentifier=md.coSimulation.modelIdentifier, instanceName="friction")
        self.slave.instantiate()
        self.slave.setupExperiment(startTime=0.0)
        self.slave.enterInitializationMode()
        if parameters:
            self.slave.setReal([self.vr[n] for n in parameters], list(parameters.values()))
        self.slave.setBoolean([self.vr["enabled"]], [enabled])
        self.slave.exitInitializationMode()
        self.outputs = [self.vr[n] for n in ("F_fric1", "F_fric2", "z1", "z2")]
        self.inputs = [self.vr["v1"], self.vr["v2"]]

    def step(self, t, h, v):
        self.slave.setReal(self.inputs, v)
        self.slave.doStep(t, h)
        return self.slave.getReal(self.outputs)

    def close(self):
        self.slave.terminate()
        self.slave.freeInstance()


def velocity(t):
    """A profile with reversals, a standstill and creeping speeds around the Stribeck velocity."""
    v1 = 0.3 * math.sin(2 * math.pi * 1.5 * t) if t < 0.6 else (0.0 if t < 0.7 else 2e-3 * math.cos(40 * t))
    v2 = -0.05 + 0.08 * math.sin(25 * t) ** 3
    return [v1, v2]


def test_fmpy_validate_finds_no_problem(fmu):
    assert validate_fmu(str(fmu)) == []


def test_source_fmu_describes_its_build(fmu):
    configurations = read_build_description(str(default_source_dir() / "sources" / "buildDescription.xml"))
    assert configurations[0].modelIdentifier == "LuGreFriction"
    md = read_model_description(str(fmu))
    files = md.buildConfigurations[0].sourceFileSets[0].sourceFiles
    assert sorted(files) == sorted(configurations[0].sourceFileSets[0].sourceFiles)
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
    assert md.coSimulation.canHandleVariableCommunicationStepSize
    starts = {v.name: float(v.start) for v in md.modelVariables if v.causality == "parameter" and v.type == "Real"}
    assert starts == DEFAULTS
    # ... which are the project's default parameter set
    ssv = read_parameter_set(project_ssp_dir() / "friction.ssv")
    assert starts == {name: ssv[name].value for name in starts}
    units = {v.name: v.unit for v in md.modelVariables if v.type == "Real"}
    assert units["v1"] == "m/s" and units["F_fric2"] == "N" and units["sigma1"] == "N.s/m"


def test_a_second_build_is_the_cached_one(fmu):
    before = fmu.stat().st_mtime_ns
    assert build_c_lugre_fmu(fmu.parent) == fmu
    assert fmu.stat().st_mtime_ns == before


@pytest.mark.parametrize("parameters", [{}, dict(sigma0=4e4, sigma1=120.0, sigma2=3.0, Fc=5.0, Fs=9.0, vs=0.02)])
def test_matches_the_python_lugre_at_1ms(unzipped, parameters):
    fmu = Friction(unzipped, parameters)
    python = LuGre(LuGreParameters(**{**DEFAULTS, **parameters}, enabled=True))
    h, worst = 1e-3, 0.0
    v0 = velocity(0.0)
    fmu.slave.setReal(fmu.inputs, v0)
    initial = fmu.slave.getReal(fmu.outputs[:2])
    assert initial == pytest.approx(python.force_on_cart(v0), abs=1e-12)
    for k in range(900):
        t = k * h
        v = velocity(t)
        F1, F2, z1, z2 = fmu.step(t, h, v)
        forces, z = python.step(v, h)
        worst = max(worst, abs(F1 - forces[0]), abs(F2 - forces[1]))
        assert (z1, z2) == pytest.approx(z, rel=1e-12, abs=1e-18)
    fmu.close()
    assert worst <= 1e-12


def test_variable_steps_match_too(unzipped):
    fmu = Friction(unzipped)
    python = LuGre(LuGreParameters(**DEFAULTS, enabled=True))
    t = 0.0
    for h in [1e-3, 1e-4, 5e-3, 2.5e-4, 0.02, 1e-3] * 20:
        v = velocity(t)
        F1, F2, *_ = fmu.step(t, h, v)
        forces, _ = python.step(v, h)
        assert [F1, F2] == pytest.approx(forces, abs=1e-12)
        t += h
    fmu.close()


def _run(fmu, t0, n, h=1e-3):
    return [fmu.step(t0 + k * h, h, velocity(t0 + k * h)) for k in range(n)]


def test_state_rollback_replays_identically(unzipped):
    fmu = Friction(unzipped)
    _run(fmu, 0.0, 150)
    state = fmu.slave.getFMUstate()
    first = _run(fmu, 0.15, 60)
    fmu.slave.setFMUstate(state)
    assert _run(fmu, 0.15, 60) == first
    fmu.slave.freeFMUstate(state)
    fmu.close()


def test_serialized_state_restores_in_another_instance(unzipped):
    a, b = Friction(unzipped), Friction(unzipped)
    _run(a, 0.0, 200)
    blob = a.slave.serializeFMUstate(a.slave.getFMUstate())
    _run(b, 0.0, 37)  # somewhere else entirely
    b.slave.setFMUstate(b.slave.deSerializeFMUstate(blob))
    assert _run(b, 0.2, 50) == _run(a, 0.2, 50)
    with pytest.raises(FMICallException):
        b.slave.deSerializeFMUstate(blob[:-1])
    a.close()
    b.close()


def test_disabled_gives_zero_force(unzipped):
    fmu = Friction(unzipped, enabled=False)
    assert all(F == 0.0 for row in _run(fmu, 0.0, 20) for F in row[:2])
    fmu.close()


def test_bad_parameters_are_refused_at_initialization(unzipped):
    with pytest.raises(FMICallException):
        Friction(unzipped, dict(Fc=10.0, Fs=5.0))


def test_parameters_are_fixed_after_initialization(unzipped):
    fmu = Friction(unzipped)
    with pytest.raises(FMICallException):
        fmu.slave.setReal([fmu.vr["sigma0"]], [1.0])
    with pytest.raises(FMICallException):
        fmu.slave.doStep(0.0, 0.0)
    fmu.close()
