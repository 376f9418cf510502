"""One-mode controllers on the sensors with a three-mode plant: the cases that diverged on the
gauges at 0.45 / 0.34 m (study/stability.py says what stable means)."""
import pytest

from flexlambda.robot.study.reference import run_reference
from flexlambda.robot.study.stability import error_bound, instability
from flexlambda.robot.study.system import component_parameters


def summary(controller: str, n_modes: int, *extra: str) -> dict:
    params = component_parameters("combined", controller,
                                  ["controller.measurement=sensors", f"plant.n_modes={n_modes}", *extra])
    return run_reference(params, scenario="combined", lyapunov=False).summary


@pytest.mark.slow
@pytest.mark.parametrize("controller", ["nlc-dob", "nlc-kf"])
def test_a_three_mode_plant_stays_bounded_on_the_sensor_gauges(controller):
    one, three = summary(controller, 1), summary(controller, 3)
    assert three["e_abs_max"] <= error_bound(one)  # it finishes, near the one-mode run


@pytest.mark.slow
def test_gauges_trusted_less_keep_nlc_dob_off_the_drive_limit():
    trust = "controller.estimator_gauge_noise=5e-6"
    one, three = summary("nlc-dob", 1, trust), summary("nlc-dob", 3, trust)
    assert instability(three, one) is None
    assert three["time_at_limit_s"] < 0.01
