"""Third-party blocks: FMUs that are not ours, alone and swapped into our system.

- Two C mass FMUs and the C LuGre FMU, wired by a hand-written SSD
  (tests/data/foreign), ring on the bristles in the presliding regime, where
  LuGre is a linear spring-damper (z ~ x, F = sigma0 x + (sigma1 + sigma2) v):
  a damped oscillator with a closed-form solution.
- The C LuGre FMU replaces the Python friction FMU in the robot system
  (``--replace friction=...``): same EE trajectory.
"""
import importlib.util
from pathlib import Path

import numpy as np
import pytest

from flexlambda.cosim.master.run import cosimulate

HERE = Path(__file__).resolve().parents[2]  # tests/
SIGMA0, SIGMA1, SIGMA2 = 1e5, 300.0, 15.0  # the C FMU's start values (= ssp/friction.ssv)


def _c_test_fmus():
    spec = importlib.util.spec_from_file_location("c_fmus", HERE / "cosim" / "conftest.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.CFMUs


@pytest.fixture(scope="module")
def foreign_system(tmp_path_factory, c_lugre_fmu, request):
    cache = Path(request.config.cache.mkdir("flexlambda_c_fmus"))
    mass = _c_test_fmus()(cache)("Mass")
    folder = tmp_path_factory.mktemp("foreign")
    ssd = (HERE / "data" / "foreign" / "SystemStructure.ssd").read_text()
    (folder / "SystemStructure.ssd").write_text(ssd.replace("@MASS@", str(mass)).replace("@LUGRE@", str(c_lugre_fmu)))
    return folder


def presliding(t, m, v0):
    """x(t) of a mass starting at its rest position with speed v0 on linear bristles."""
    w = np.sqrt(SIGMA0 / m)
    zeta = (SIGMA1 + SIGMA2) / (2 * np.sqrt(SIGMA0 * m))
    wd = w * np.sqrt(1 - zeta**2)
    return v0 / wd * np.exp(-zeta * w * t) * np.sin(wd * t)


def relative_errors(system, step):
    r = cosimulate(system, step=step, stop=0.05, algorithm="gauss-seidel",
                   record=["cart1.x", "cart2.x"])
    t = r.column("time")
    errors = []
    for name, m, v0 in (("cart1.x", 3.0, 1e-5), ("cart2.x", 2.0, -2e-5)):
        exact = presliding(t, m, v0)
        errors.append(np.abs(r.column(name) - exact).max() / np.abs(exact).max())
    return np.array(errors)


def test_foreign_fmus_match_the_analytic_presliding_oscillation(foreign_system):
    coarse = relative_errors(foreign_system, 5e-5)
    fine = relative_errors(foreign_system, 2.5e-5)
    finest = relative_errors(foreign_system, 1e-5)
    assert np.all(finest < 0.01), finest
    order = np.log2(coarse / fine)
    # explicit coupling with held inputs is first order
    assert np.all((order > 0.8) & (order < 1.3)), order


def test_c_friction_fmu_swapped_in_gives_the_python_result(robot_build, c_lugre_fmu):
    from flexlambda.robot.study.cosim_profile import robot_cosimulate

    ssp = robot_build / "LambdaRobot.ssp"
    common = dict(scenario="combined", controller="nlc-dob", step=1e-3, stop=0.5)
    python = robot_cosimulate(ssp, **common)
    native = robot_cosimulate(ssp, replace={"friction": str(c_lugre_fmu)}, **common)
    deviation = np.hypot(python.column("x_ee") - native.column("x_ee"),
                         python.column("y_ee") - native.column("y_ee"))
    assert np.abs(python.column("F_fric1")).max() > 1.0  # friction did act
    assert deviation.max() < 1e-9, deviation.max()
