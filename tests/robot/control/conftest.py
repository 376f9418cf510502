"""Fixtures of the controller tests."""
import pytest

from flexlambda.robot.model.robot import RobotModel


@pytest.fixture(scope="module")
def model(params):
    """The controller's model of the module's ``params``."""
    return RobotModel(params)
