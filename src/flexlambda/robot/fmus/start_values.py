"""What the robot's signals read before the first step: the robot at rest in its start pose.

The plant FMU starts there (in static equilibrium, the EE at x_ee_start, y_ee_start), and the
Controller FMU's inputs take the same values as their start values, so that a Controller run
alone, or in a tool that does not initialize it from the plant, sees the robot at rest instead
of every coordinate at zero (a singular configuration, where the laws command tens of kN).
"""
from __future__ import annotations

import functools
from typing import Mapping

from ..model.plant import Plant, start_state
from ..model.robot import RobotModel
from ..model.sensors import SensorModel
from .interface import controller_inputs, plant_outputs


def signals_at_rest(params: Mapping) -> dict[str, float]:
    """The plant's outputs at rest in its start pose, by name (sensor channels noise-free)."""
    model = RobotModel(params)
    x0 = start_state(model, params)
    plant = Plant(model, x0, 5e-4)  # the step does not matter: the plant is not advanced
    values = plant.one_mode_outputs() + SensorModel(params, model.n).ideal(plant.q, plant.qd)
    return dict(zip((name for name, _ in plant_outputs(1)), map(float, values)))


def controller_start_values(params: Mapping, n_modes: int) -> list[float]:
    """The Controller FMU's input start values: its inputs as the plant at rest gives them.

    Kept per parameter set: fmi2Reset constructs the Controller anew before every run of a warm
    worker, always with the same defaults, and the pose and the gauges' modes take milliseconds.
    """
    key = (n_modes, tuple(sorted(params.items())))
    try:
        return list(_start_values(key))
    except TypeError:  # a value that cannot be a key: computed every time
        return _start_values.__wrapped__(key)


@functools.lru_cache(maxsize=8)
def _start_values(key: tuple) -> list[float]:
    n_modes, items = key
    at_rest = signals_at_rest(dict(items))
    return [at_rest[name] for name, _ in controller_inputs(n_modes)]
