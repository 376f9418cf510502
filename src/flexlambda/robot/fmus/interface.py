"""The robot FMUs' variable names and units, as docs/interfaces.md documents them.

One place for the contract that the plant, the controller and the SSP system
share: the plant's outputs are the controller's inputs, name for name. The
plant gives its true coordinates and, through its sensor model
(model/sensors.py), what the robot's sensors report (SENSOR_CHANNELS: the
encoders and the two strain gauges); the controller reads the sensor
channels, and the true coordinates only with ``measurement = ideal``.
"""
from __future__ import annotations

from ..model.sensors import CHANNELS as SENSOR_CHANNELS

PLANT_INPUTS = (("u1", "N"), ("u2", "N"), ("F_fric1", "N"), ("F_fric2", "N"), ("f_ee_x", "N"), ("f_ee_y", "N"))
CONTROLLER_OUTPUTS = (("u1", "N"), ("u2", "N"), ("d_hat1", "N"), ("d_hat2", "N"), ("x_ee_d", "m"),
                      ("y_ee_d", "m"), ("strain_d", "1"))


def coordinates(n_modes: int) -> list[tuple[str, str]]:
    """q = [s1, s2, alpha1, alpha2, qe1..qeN] then q' = [v1, v2, dalpha1, dalpha2, dqe1..dqeN]."""
    qe = [(f"qe{i}", "1") for i in range(1, n_modes + 1)]
    dqe = [(f"dqe{i}", "1/s") for i in range(1, n_modes + 1)]
    return ([("s1", "m"), ("s2", "m"), ("alpha1", "rad"), ("alpha2", "rad")] + qe
            + [("v1", "m/s"), ("v2", "m/s"), ("dalpha1", "rad/s"), ("dalpha2", "rad/s")] + dqe)


def plant_outputs(n_modes: int) -> list[tuple[str, str]]:
    """The plant's outputs in the order the LambdaRobot FMU declares them, then its sensor channels."""
    return coordinates(n_modes) + [("x_ee", "m"), ("y_ee", "m"), ("strain", "1")] + list(SENSOR_CHANNELS)


def controller_inputs(n_modes: int) -> list[tuple[str, str]]:
    """The controller's inputs: the true coordinates (read with measurement = ideal), then the sensors'."""
    return coordinates(n_modes) + list(SENSOR_CHANNELS)
