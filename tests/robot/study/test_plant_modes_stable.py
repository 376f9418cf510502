"""One-mode controllers on the sensors with a plant of more modes (study/stability.py says what stable
means), and the linearized loop that says why the gains' schedule is needed (study/spillover.py)."""
import numpy as np
import pytest

from flexlambda.robot.control.controllers import build_controller
from flexlambda.robot.control.kinds import KINDS
from flexlambda.robot.study.reference import run_reference
from flexlambda.robot.study.spillover import continuous_poles, sampled_loop
from flexlambda.robot.study.stability import instability
from flexlambda.robot.study.system import component_parameters


def parameters(scenario: str, controller: str, n_modes: int, seed: int = 1) -> dict:
    return component_parameters(scenario, controller, ["controller.measurement=sensors", f"plant.n_modes={n_modes}",
                                                       f"plant.noise_seed={seed}"])


def summary(scenario: str, controller: str, n_modes: int, seed: int = 1) -> dict:
    return run_reference(parameters(scenario, controller, n_modes, seed), scenario=scenario, lyapunov=False).summary


@pytest.mark.slow
@pytest.mark.parametrize("scenario", ["undisturbed", "combined"])
@pytest.mark.parametrize("controller", KINDS)
def test_every_controller_is_stable_on_a_three_mode_plant(controller, scenario):
    one, three = summary(scenario, controller, 1), summary(scenario, controller, 3)
    assert instability(three, one) is None


@pytest.mark.slow
@pytest.mark.parametrize("seed", [2, 3, 4])
@pytest.mark.parametrize("scenario", ["undisturbed", "friction", "combined"])
def test_the_new_controller_is_stable_on_a_three_mode_plant_whatever_the_noise(scenario, seed):
    """On the sensors a run is one draw of its noise (docs/results.md "The noise's share"): lq-kf's
    three-mode verdict holds for other seeds than the shipped one, not only for it."""
    one, three = summary(scenario, "lq-kf", 1, seed), summary(scenario, "lq-kf", 3, seed)
    assert instability(three, one) is None


@pytest.fixture(scope="module")
def loop():
    """nlc on the sensors and the parameters of a three-mode plant; its end pose."""
    params = parameters("undisturbed", "nlc", 3)
    ctrl = build_controller(params["controller"])
    path = ctrl.traj.parameters
    return ctrl, params["plant"], (path.x_end, path.y_end)


@pytest.mark.slow  # the controller and two linearizations: about 2 s
def test_the_shipped_gains_lose_the_third_mode_at_the_end_pose_the_schedule_keeps_it(loop):
    ctrl, plant, end = loop
    shipped = continuous_poles(sampled_loop(plant, ctrl, end, ctrl.blended_gains(0.0)), ctrl.h)
    scheduled = continuous_poles(sampled_loop(plant, ctrl, end, ctrl.gains_along(1.0)), ctrl.h)
    growing = shipped[shipped.real > 0]
    assert len(growing) == 1 and 40 < growing[0].imag / (2 * np.pi) < 50  # the third mode, near 47 Hz
    assert scheduled.real.max() < 0


@pytest.mark.slow
def test_the_schedule_leaves_the_gains_alone_where_the_loads_act(loop):
    ctrl, _, _ = loop
    assert np.array_equal(ctrl.gains_along(0.5), ctrl.blended_gains(0.0))
    assert np.allclose(ctrl.gains_along(1.0), ctrl.rest_gains, rtol=1e-12, atol=0)
