"""Where an EE error comes from: the carts' position versus the link's deflection.

The EE of the rigid mechanism at the measured cart positions (qe = 0, the loop
closed by the passive angles) splits the absolute error into the part the
drives leave (rigid EE vs desired path) and the part the long link's bending
adds (actual EE vs rigid EE). For ``fl``, whose rigid feedforward plans no
deflection, the second part is its error; the flexible feedforward plans the
deflection and moves the carts so that the bent link puts the EE on the path.
"""
from __future__ import annotations

import numpy as np

from ..model.robot import RobotModel


def add_rigid_ee(columns: dict, model: RobotModel) -> dict:
    """The run's columns with ``x_ee_rigid``, ``y_ee_rigid`` added (RobotModel.rigid_ee)."""
    r = model.rigid_ee(columns["s1"], columns["s2"])
    return {**columns, "x_ee_rigid": r[:, 0], "y_ee_rigid": r[:, 1]}


def error_split(columns: dict) -> tuple[np.ndarray, np.ndarray]:
    """(carts' error ||r_rigid − r_d||, deflection ||r − r_rigid||) along a run with the rigid EE columns [m]."""
    cart = np.hypot(columns["x_ee_rigid"] - columns["x_ee_d"], columns["y_ee_rigid"] - columns["y_ee_d"])
    bend = np.hypot(columns["x_ee"] - columns["x_ee_rigid"], columns["y_ee"] - columns["y_ee_rigid"])
    return cart, bend
