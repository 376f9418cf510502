"""Fixtures of the controller tests."""
import pytest

from flexlambda.robot.control.controllers import build_controller
from flexlambda.robot.model.robot import RobotModel


@pytest.fixture(scope="module")
def model(params):
    """The controller's model of the module's ``params``."""
    return RobotModel(params)


@pytest.fixture(scope="module")
def controller(params, model):
    """The controller the module's ``params`` name, on ``model``."""
    return build_controller(params, model=model)
