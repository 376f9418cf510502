"""A third-party master runs our archive: libcosim (libcosimpy, CosimExecution.from_ssp_file) on LambdaRobot.ssp.

libcosim's fixed-step algorithm steps every component on the values of the
previous exchange (Jacobi-like), so its EE trajectory is compared with our
master's ``jacobi`` run at the same 1 ms step: the same FMUs fed the same
values, equal to round-off. Against our default Gauss-Seidel run and the
monolithic reference the difference is the coupling delay, within the
co-simulation's tolerance, 0.05 mm.

What libcosim does not read as the SSP standard allows (see the comment at
the top of ssp/LambdaRobot.ssd): it applies only the first ParameterBinding
of each component and no system-level binding. So a scenario, which is a
system-level parameter set, is given to libcosim as initial values; with
none, libcosim runs the FMUs' start values, which equal the components'
default bindings (both disturbances on: the ``combined`` task).
"""
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))

from libcosim_child import run_libcosim  # noqa: E402

pytest.importorskip("libcosimpy")

pytestmark = pytest.mark.slow  # long end-to-end runs: not in the fast loop (-m 'not slow')

STEP, STOP = 1e-3, 0.9
TOLERANCE = 0.05e-3  # [m] the co-simulation's allowed deviation from the reference
ROUND_OFF = 1e-12  # [m] the same FMUs on the same values


@pytest.fixture(scope="session")
def archive(robot_fmus):
    return robot_fmus["ssp"]


# scenario -> libcosim's initial values; "combined" is what the FMUs' start values already are
SCENARIOS = {
    "undisturbed": {"friction.enabled": False, "load.enabled": False, "controller.controller": "nlc-dob"},
    "combined": {},
}


@pytest.fixture(scope="session")
def libcosim_runs(archive):
    runs = {}
    for scenario, initial in SCENARIOS.items():
        run = run_libcosim(archive, step=STEP, stop=STOP, initial=initial, record=["plant.x_ee", "plant.y_ee"])
        assert run.returncode == 0, f"libcosim child exited with {run.returncode}: {run.stderr[-2000:]}"
        runs[scenario] = run
    return runs


def ours(archive, scenario, algorithm):
    from flexlambda.robot.study.cosim_profile import robot_cosimulate

    result = robot_cosimulate(archive, scenario=scenario, controller="nlc-dob", step=STEP, stop=STOP, algorithm=algorithm)
    return result.column("time"), result.column("x_ee"), result.column("y_ee")


def deviation(run, x, y) -> float:
    """Largest EE distance [m] between libcosim's samples (t = 0 .. stop - step) and rows of the same times."""
    n = len(run.series["time"])
    lx, ly = np.array(run.series["plant.x_ee"]), np.array(run.series["plant.y_ee"])
    return float(np.max(np.hypot(lx - x[:n], ly - y[:n])))


def test_libcosim_runs_the_whole_archive(libcosim_runs):
    for run in libcosim_runs.values():
        assert run.ok
        assert run.sim_time == pytest.approx(STOP)
        assert run.series["time"] == pytest.approx([k * STEP for k in range(round(STOP / STEP))])


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_libcosim_matches_our_jacobi_master(archive, libcosim_runs, scenario):
    t, x, y = ours(archive, scenario, "jacobi")
    run = libcosim_runs[scenario]
    assert np.allclose(t[:len(run.series["time"])], run.series["time"], atol=1e-12)
    found = deviation(run, x, y)
    print(f"\n{scenario}: libcosim vs our jacobi master, max EE deviation {found:.3g} m")
    assert found <= ROUND_OFF


def test_libcosim_against_gauss_seidel_and_the_reference(archive, libcosim_runs):
    from flexlambda.robot.study.reference import run_reference
    from flexlambda.robot.study.system import component_parameters

    run = libcosim_runs["undisturbed"]
    _, x, y = ours(archive, "undisturbed", "gauss-seidel")
    against_gs = deviation(run, x, y)
    reference = run_reference(component_parameters("undisturbed", "nlc-dob"), step=STEP, stop=STOP).columns
    against_reference = deviation(run, reference["x_ee"], reference["y_ee"])
    print(f"\nundisturbed: libcosim vs our gauss-seidel {against_gs:.3g} m, vs the monolithic reference "
          f"{against_reference:.3g} m")
    # Jacobi holds the controller's output one step longer: a real but small difference
    assert 0 < against_gs <= TOLERANCE
    assert against_reference <= TOLERANCE
