"""The physical limit's linear program (study/performance_bound.py)."""
import json

import numpy as np
import pytest

from flexlambda.robot.study.performance_bound import (Detection, SampledSystem, detection, ee_force_step, evidence,
                                                        limited, minimum_peak, sensing_limited)
from flexlambda.robot.study.reference import run_reference
from flexlambda.robot.study.system import component_parameters

H = 1e-3


def integrator(N, u_max, force=(1.0,)):
    """x' = u + f, f a unit step from t = 0; u may act from the second sample on."""
    ny = len(force)
    eye = np.eye(ny)
    return SampledSystem(Phi=np.tile(eye, (N, 1, 1)), Gamma=np.tile(H * eye, (N, 1, 1)),
                         w=np.tile(H * np.asarray(force, float), (N, 1)), C=np.tile(eye, (N + 1, 1, 1)),
                         u_low=np.full((N, ny), -u_max), u_high=np.full((N, ny), u_max), free_from=1)


def test_an_integrator_that_can_cancel_the_step_peaks_after_one_sample():
    # x_1 = h whatever the controller does; u_1 = -2 brings it back to 0 at once
    found = minimum_peak(integrator(20, u_max=2.5))
    assert found.bound == pytest.approx(H, rel=1e-9)
    assert found.u[0] == 0.0 and np.abs(found.u).max() <= 2.5 + 1e-12


def test_an_integrator_weaker_than_the_step_drifts_to_the_horizon():
    # |u| <= 0.4 against a unit force: the best is full opposition, x_N = h + (N - 1) h (1 - 0.4)
    N = 20
    found = minimum_peak(integrator(N, u_max=0.4))
    assert found.bound == pytest.approx(H + (N - 1) * H * 0.6, rel=1e-9)


def test_the_polygon_brackets_the_euclidean_peak():
    # two integrators pushed along (1, 2): the first sample's |x_1| = h sqrt(5) is unavoidable
    found = minimum_peak(integrator(10, u_max=5.0, force=(1.0, 2.0)), directions=8)
    exact = H * np.sqrt(5.0)
    assert found.bound <= exact * (1 + 1e-9)
    assert found.bound >= exact * np.cos(np.pi / 8) * (1 - 1e-9)
    assert exact * (1 - 1e-9) <= found.peak <= found.bound / np.cos(np.pi / 8) * (1 + 1e-9)


@pytest.mark.slow
def test_a_stronger_drive_lowers_the_bound():
    problem = ee_force_step(component_parameters("ee_force", "nlc"), window=0.03)
    bounds = [minimum_peak(limited(problem, u_max), error_scale=1e-3).bound for u_max in (50.0, 150.0)]
    assert bounds[1] < bounds[0]
    assert 0.0 < bounds[1]


@pytest.fixture(scope="module")
def bound() -> float:
    """The 150 N drive's bound on the EE force step: one linear program for both measurements."""
    return minimum_peak(limited(ee_force_step(component_parameters("ee_force", "nlc")), 150.0),
                        error_scale=1e-3).bound


@pytest.mark.slow
@pytest.mark.parametrize("measurement", ["ideal", "sensors"])
def test_no_controller_beats_the_bound(bound, measurement):
    for controller in ("fl", "nlc", "nlc-dob", "nlc-mdob"):
        params = component_parameters("ee_force", controller, [f"controller.measurement={measurement}"])
        summary = run_reference(params, scenario="ee_force", lyapunov=False).summary
        assert summary["u_peak"] <= 150.0 + 1e-9
        assert summary["e_abs_max"] > bound, controller


# -- the bound on the sensors -------------------------------------------------------------

def test_a_channel_without_noise_tells_the_step_once_it_moves():
    response = np.array([[0.0, 0.0], [0.0, 1e-12], [0.0, 2e-12]])
    found = Detection.of(response, np.array([1.0, 0.0]), confidence=0.99)
    assert found.evidence[0] == 0.0 and np.isinf(found.evidence[1])
    assert found.first == 1


def test_the_evidence_adds_the_readings_in_noise_units():
    response = np.array([[0.0], [3.0], [4.0]])
    d = evidence(response, np.array([4.0]))
    assert d[1] == pytest.approx(1.5) and d[2] == pytest.approx(np.hypot(1.5, 2.0))


def sensed_integrator_bounds(noises, N=20, u_max=2.5, confidence=0.95):
    """An integrator whose position is read with Gaussian noise: the sensing bound per noise RMS."""
    system = integrator(N, u_max)
    response = np.arange(N + 1)[:, None] * H  # its position under the step alone
    full = minimum_peak(system).bound
    bounds = []
    for noise in noises:
        seen = Detection.of(response, np.array([noise * noise]), confidence)
        bounds.append(minimum_peak(sensing_limited(system, seen.first)).bound)
    return full, bounds


def test_the_sensing_bound_rises_with_the_noise_and_is_the_full_one_without():
    full, bounds = sensed_integrator_bounds([1e-9, 1e-4, 3e-4, 1e-3])
    assert bounds[0] == full
    assert all(a <= b for a, b in zip(bounds, bounds[1:]))
    assert bounds[-1] > full


def test_a_surer_test_reacts_later():
    system, response = integrator(20, 2.5), np.arange(21)[:, None] * H
    firsts = [Detection.of(response, np.array([1e-6]), c).first for c in (0.6, 0.9, 0.999)]
    assert all(a <= b for a, b in zip(firsts, firsts[1:])) and firsts[0] < firsts[-1]
    assert minimum_peak(sensing_limited(system, firsts[-1])).bound > minimum_peak(system).bound


@pytest.mark.slow
def test_the_robots_sensing_bound_rises_with_the_sensors_noise():
    params = component_parameters("ee_force", "nlc")
    problem = ee_force_step(params, window=0.03)
    system = limited(problem, 150.0)
    full = minimum_peak(system, error_scale=1e-3).bound
    bounds = []
    for scale in (1e-6, 0.5, 1.0, 2.0):
        sensors = dict(params["plant"], strain_noise=scale * float(params["plant"]["strain_noise"]),
                       encoder_resolution=scale * float(params["plant"]["encoder_resolution"]))
        seen = detection(problem, sensors)
        bounds.append(minimum_peak(sensing_limited(system, seen.first), error_scale=1e-3).bound)
    assert bounds[0] == full
    assert all(a <= b for a, b in zip(bounds, bounds[1:]))
    assert bounds[2] > full


@pytest.mark.slow
def test_the_bound_command_gives_both_bounds(tmp_path, capsys):
    from flexlambda.cli import main

    out = tmp_path / "bound.json"
    assert main(["bound", "--limits", "150", "--window", "0.03", "--json", str(out)]) == 0
    figures = json.loads(out.read_text())
    row, = figures["limits"]
    assert figures["first_reacting_sample"] > 1  # the default sensors do not tell the step at once
    assert row["sensing_bound"] > row["bound"] > 0.0
    assert "bound on the sensors" in capsys.readouterr().out
