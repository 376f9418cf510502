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


def rigid_ee(model: RobotModel, s1: np.ndarray, s2: np.ndarray) -> np.ndarray:
    """(n x 2) EE positions of the rigid mechanism (qe = 0) with the carts at s1, s2."""
    out = np.empty((len(s1), 2))
    q = np.zeros(model.nq)
    for k, (a, b) in enumerate(zip(s1, s2)):
        q[0], q[1] = a, b
        q[2], q[3] = model.assemble(a, b)
        out[k] = model.ee(q)[0]
    return out


def add_rigid_ee(columns: dict, model: RobotModel) -> dict:
    """The run's columns with ``x_ee_rigid``, ``y_ee_rigid`` added."""
    r = rigid_ee(model, columns["s1"], columns["s2"])
    return {**columns, "x_ee_rigid": r[:, 0], "y_ee_rigid": r[:, 1]}


def error_split(columns: dict) -> tuple[np.ndarray, np.ndarray]:
    """(carts' error ||r_rigid − r_d||, deflection ||r − r_rigid||) along a run with the rigid EE columns [m]."""
    cart = np.hypot(columns["x_ee_rigid"] - columns["x_ee_d"], columns["y_ee_rigid"] - columns["y_ee_d"])
    bend = np.hypot(columns["x_ee"] - columns["x_ee_rigid"], columns["y_ee"] - columns["y_ee_rigid"])
    return cart, bend
