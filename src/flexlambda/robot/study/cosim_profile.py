"""How a co-simulation of the robot system is recorded and presented.

The master records ``COMPONENT.VARIABLE`` outputs of any system; for ours the
interfaces spec fixes the result columns (``x_ee``, ``e_abs``, ...) and the
summary metrics. This profile recognizes the system by its components and
variables, picks what to record, renames, and adds e_abs and the metrics —
so ``flexlambda run`` on our system writes the same files as
``flexlambda reference``.
"""
from __future__ import annotations

import numpy as np

from ...cosim.master.run import register_profile
from ..parameters import plain_values
from .metrics import COLUMNS, drive_metrics, e_abs, strain_residual

# result column -> COMPONENT.VARIABLE
SOURCES = {
    "x_ee": "plant.x_ee", "y_ee": "plant.y_ee", "x_ee_d": "controller.x_ee_d", "y_ee_d": "controller.y_ee_d",
    "strain": "plant.strain", "strain_d": "controller.strain_d", "s1": "plant.s1", "s2": "plant.s2",
    "v1": "plant.v1", "v2": "plant.v2", "u1": "controller.u1", "u2": "controller.u2",
    "F_fric1": "friction.F_fric1", "F_fric2": "friction.F_fric2", "f_ee_x": "load.f_ee_x",
    "f_ee_y": "load.f_ee_y", "d_hat1": "controller.d_hat1", "d_hat2": "controller.d_hat2",
}


class RobotProfile:
    """Result columns of the interfaces spec from the recorded outputs."""

    def __init__(self, motion_end: float, u_max: float = float("inf")):
        self.motion_end = motion_end
        self.u_max = u_max

    def columns(self, names, data):
        index = {name: i for i, name in enumerate(names)}
        table = {"time": data[:, 0]}
        for column, source in SOURCES.items():
            table[column] = data[:, index[source]]
        table["e_abs"] = e_abs(table)
        ordered = list(COLUMNS)
        return ordered, np.column_stack([table[c] for c in ordered]) if len(data) else np.zeros((0, len(ordered)))

    def metrics(self, names, data):
        col = {name: data[:, i] for i, name in enumerate(names)}
        err = col["e_abs"]
        return {"e_abs_max": float(err.max()), "e_abs_rms": float(np.sqrt(np.mean(err**2))),
                "strain_residual": strain_residual(col["time"], col["strain"], self.motion_end),
                **drive_metrics(col["time"], col["u1"], col["u2"], self.u_max)}


def _controller_value(spec, params, name):
    value = None
    controller = spec.components["controller"]
    for binding in controller.parameter_bindings:
        values = plain_values(binding.named_values())
        value = values.get(name, value)
    for text in params:
        key, _, v = text.partition("=")
        if key == f"controller.{name}":
            value = float(v)
    return float(value)


def robot_profile(spec, params):
    """The recording for our system, None for any other."""
    needed = {source.split(".")[0] for source in SOURCES.values()}
    if not needed <= set(spec.components):
        return None
    for source in SOURCES.values():
        component, variable = source.split(".")
        if variable not in spec.components[component].connectors:
            return None
    try:
        motion_end = _controller_value(spec, params, "t_m") + _controller_value(spec, params, "T")
    except (TypeError, ValueError):
        return None
    try:
        u_max = _controller_value(spec, params, "u_max")
    except (TypeError, ValueError):  # a controller without a drive limit
        u_max = float("inf")
    return list(dict.fromkeys(SOURCES.values())), RobotProfile(motion_end, u_max)


register_profile(robot_profile)
