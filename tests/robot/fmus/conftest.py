"""Fixtures of the robot FMU tests."""
from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def native_build(robot_build) -> Path:
    """robot_build with its native flavours beside the Python FMUs: robot_build/native/ (FMI 2.0) and
    robot_build/fmi3/ (FMI 3.0), each with its LambdaRobot.ssp (project.default_system builds them once)."""
    from flexlambda.robot import project

    for flavour in ("native", "fmi3"):
        project.default_system(flavour)
    return robot_build
