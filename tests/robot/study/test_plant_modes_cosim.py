"""A plant of more modes than the controller's model, in the co-simulation and in the reference."""
import numpy as np
import pytest

from flexlambda.robot.study.cosim_profile import robot_cosimulate
from flexlambda.robot.study.reference import run_reference
from flexlambda.robot.study.system import component_parameters


@pytest.mark.slow
@pytest.mark.parametrize("measurement", ["sensors", "ideal"])
def test_a_three_mode_plant_under_a_one_mode_controller_is_the_references_experiment(robot_build, measurement):
    params = ["plant.n_modes=3", f"controller.measurement={measurement}"]
    ref = run_reference(component_parameters("undisturbed", "nlc", params), stop=0.3, lyapunov=False)
    cos = robot_cosimulate(robot_build / "LambdaRobot.ssp", scenario="undisturbed", controller="nlc",
                           params=params, stop=0.3)
    assert np.array_equal(cos.column("x_ee"), ref.columns["x_ee"])  # no coupling error undisturbed
    assert np.array_equal(cos.column("strain"), ref.columns["strain"])
    assert np.ptp(ref.columns["strain"]) > 0  # the motion did bend the link
