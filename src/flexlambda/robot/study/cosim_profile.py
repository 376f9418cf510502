"""How a co-simulation of the robot system is recorded and presented, and the run with the
robot's defaults.

The master records ``COMPONENT.VARIABLE`` outputs of any system; for ours the
result files of docs/interfaces.md §6 have the columns (``x_ee``, ``e_abs``, ...) and the
summary metrics. ``RobotProfile`` recognizes the system by its components and
connectors, picks what to record, renames, and adds e_abs and the metrics —
so ``flexlambda run`` on our system writes the same files as
``flexlambda reference``; on any other system it keeps every output as it is.
``robot_cosimulate`` is the one co-simulation call of the application (the
run command, the paper, the sweep): the project's system unless told
otherwise, ``--controller``, and this profile.
"""
from __future__ import annotations

import numpy as np

from .metrics import COLUMNS, drive_metrics, e_abs, strain_residual
from .system import controller_param

# result column -> COMPONENT.VARIABLE
SOURCES = {
    "x_ee": "plant.x_ee", "y_ee": "plant.y_ee", "x_ee_d": "controller.x_ee_d", "y_ee_d": "controller.y_ee_d",
    "strain": "plant.strain", "strain_d": "controller.strain_d", "s1": "plant.s1", "s2": "plant.s2",
    "v1": "plant.v1", "v2": "plant.v2", "u1": "controller.u1", "u2": "controller.u2",
    "F_fric1": "friction.F_fric1", "F_fric2": "friction.F_fric2", "f_ee_x": "load.f_ee_x",
    "f_ee_y": "load.f_ee_y", "d_hat1": "controller.d_hat1", "d_hat2": "controller.d_hat2",
}
# The controller's parameters that end the motion: t_m + T.
MOTION = ("t_m", "T")


def is_robot_system(spec) -> bool:
    """Does ``spec`` (a SystemStructure) have every connector the result columns come from?"""
    for source in SOURCES.values():
        component, variable = source.split(".")
        if component not in spec.components or variable not in spec.components[component].connectors:
            return False
    return all(name in spec.components["controller"].connectors for name in MOTION)


class RobotProfile:
    """The result columns of docs/interfaces.md §6 from the recorded outputs (any other system: as recorded)."""

    metric_columns = ("time", "e_abs", "strain", "u1", "u2")  # what ``metrics`` reads of the written columns

    def __init__(self):
        self.robot = False

    def record(self, spec):
        self.robot = is_robot_system(spec)
        return list(dict.fromkeys(SOURCES.values())) if self.robot else None

    def columns(self, names, data):
        if not self.robot:
            return names, data
        index = {name: i for i, name in enumerate(names)}
        table = {"time": data[:, 0]}
        for column, source in SOURCES.items():
            table[column] = data[:, index[source]]
        table["e_abs"] = e_abs(table)
        ordered = list(COLUMNS)
        return ordered, np.column_stack([table[c] for c in ordered]) if len(data) else np.zeros((0, len(ordered)))

    def metrics(self, names, data, parameters):
        if not self.robot:
            return {}
        col = {name: data[:, i] for i, name in enumerate(names)}
        err = col["e_abs"]
        motion_end = sum(float(parameters["controller"][name]) for name in MOTION)
        u_max = float(parameters["controller"].get("u_max", float("inf")))  # a controller without a drive limit
        return {"e_abs_max": float(err.max()), "e_abs_rms": float(np.sqrt(np.mean(err**2))),
                "strain_residual": strain_residual(col["time"], col["strain"], motion_end),
                **drive_metrics(col["time"], col["u1"], col["u2"], u_max)}


def robot_options(ssp=None, controller: str | None = None, params=(), summary_extra: dict | None = None,
                  flavour: str = "python") -> dict:
    """The robot's defaults as arguments of ``cosimulate``: the project's system of that ``flavour``
    (python, native, fmi3) unless ``ssp``, ``--controller`` (first, so a --param may still override it),
    RobotProfile."""
    from ..project import default_system

    texts = ([controller_param(controller)] if controller else []) + list(params)
    return {"ssp": ssp if ssp is not None else default_system(flavour), "params": texts, "profile": RobotProfile(),
            "summary_extra": {"controller": controller, **(summary_extra or {})}}


def robot_cosimulate(ssp=None, *, controller: str | None = None, params=(), summary_extra: dict | None = None,
                     flavour: str = "python", warm: bool = False, **options):
    """``cosimulate`` (options: those of ``cosim.master.run.prepare``) with the robot's defaults; ``warm``:
    on this process's loaded FMUs of the system (cosim/master/warm.py), the same result."""
    options = {**robot_options(ssp, controller, params, summary_extra, flavour), **options}
    if warm:
        from ...cosim.master.warm import warm_system

        return warm_system(options["ssp"]).cosimulate(**options)
    from ...cosim.master.run import cosimulate

    return cosimulate(**options)
