"""The plant's own number of modes: what a one-mode controller reads of a plant with more."""
import numpy as np
import pytest

from flexlambda.cosim.errors import UserError
from flexlambda.robot.model.plant import Plant, equilibrium_state, one_mode_coordinates
from flexlambda.robot.model.robot import RobotModel
from flexlambda.robot.parameters import load_parameter_set
from flexlambda.robot.study.reference import ClosedLoop
from flexlambda.robot.study.system import component_parameters


@pytest.fixture(scope="module")
def params():
    return load_parameter_set("robot")


@pytest.mark.parametrize("n_modes", [2, 3])
def test_the_one_mode_coordinates_put_the_ee_where_the_plant_has_it(params, n_modes):
    plant_model, one_mode = RobotModel(params, n_modes=n_modes), RobotModel(params, n_modes=1)
    x = equilibrium_state(plant_model, params["x_ee_start"], params["y_ee_start"])
    x[2:2 + n_modes] = np.linspace(4e-3, -1e-3, n_modes)  # a deflection in every mode
    x[4 + n_modes:] = np.linspace(-0.2, 0.3, n_modes)
    q, qd = plant_model.expand(x)
    q1, qd1 = one_mode_coordinates(plant_model, q, qd)
    r, J, _ = plant_model.ee(q, qd)
    r1, J1, _ = one_mode.ee(q1, qd1)
    assert q1.shape == (5,) and np.array_equal(q1[:4], q[:4])
    assert np.abs(r1 - r).max() < 1e-12  # the tip deflection is the modal sum
    assert np.abs(J1 @ qd1 - J @ qd).max() < 1e-12  # and so is its rate: the EE velocity


def test_the_plant_reports_its_one_mode_coordinates(params):
    model = RobotModel(params, n_modes=3)
    plant = Plant(model, equilibrium_state(model, params["x_ee_start"], params["y_ee_start"]), 5e-4)
    plant.advance(2e-2, (3.0, -2.0), (0.5, -0.5))
    q1, qd1 = one_mode_coordinates(model, plant.q, plant.qd)
    assert plant.one_mode_outputs() == [*q1, *qd1, *plant.r_ee, plant.strain]
    assert abs(q1[4]) > 1e-7  # the link did bend


def test_a_controller_of_more_modes_than_one_needs_the_plants_own_count():
    parameters = component_parameters("undisturbed", "nlc", ["plant.n_modes=3", "controller.n_modes=2"])
    with pytest.raises(UserError, match="a controller of 2 modes needs a plant of as many"):
        ClosedLoop(parameters, step=1e-3, coupling_step=1e-4, lyapunov=False)
