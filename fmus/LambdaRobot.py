"""LambdaRobot: the flexible lambda robot as an FMI 2.0 co-simulation FMU (pythonfmu adapter).

The physics is flexlambda's ``Plant``: each doStep advances it by the step
with the inputs held (cart force = drive force u + friction), in fixed
Runge-Kutta substeps of at most ``internal_step``. Outputs are the state at
the end of the step: no output depends directly on an input.

Outputs: the true state in the coordinates of the one-mode controller (s1,
s2, alpha1, alpha2, qe1, their rates; with more modes, qe1 is the tip
deflection sum_i qe_i of the plant's modes, model/plant.py
one_mode_coordinates), the EE position and the strain at gauge 1 of the full
plant, then the sensor channels enc_s1, enc_s2, enc_v1, enc_v2, gauge1,
gauge2, what the robot's encoders and strain gauges report of every mode
(model/sensors.py: quantized, noisy, optionally delayed; read at the end of
every step).

Parameters: every entry of the bundled robot.ssv and sensors.ssv (the
project's defaults), plus ``internal_step``. ``n_modes`` is the plant's own
model (1 up to the kernel's limit, lr_nmax); the interface does not change
with it. The model is built once, when initialization ends, from the
parameters the master set.
"""
from pythonfmu import Fmi2Causality, Fmi2Variability, Real

from flexlambda.cosim.fmu.parameter_variables import (adapter_resource, parameter_units,
                                                register_parameter_set, resource)
from flexlambda.robot.fmus.interface import PLANT_INPUTS as INPUTS, plant_outputs as output_names
from flexlambda.cosim.fmu.slave import StatefulSlave, computed_until_assigned
from flexlambda.robot.model.plant import Plant, start_state
from flexlambda.robot.model.robot import RobotModel
from flexlambda.robot.model.sensors import SensorModel

DEFAULT_INTERNAL_STEP = 5e-4  # [s]; bench/bench_model.py shows its error against an adaptive reference

_ROBOT_SSV = adapter_resource(__file__, "robot.ssv")
_SENSORS_SSV = adapter_resource(__file__, "sensors.ssv")
# The outputs are a one-mode model's coordinates whatever the plant's n_modes.
OUTPUTS = output_names(1)
# do_step unpacks the input list in this order
if tuple(name for name, _ in INPUTS) != ("u1", "u2", "F_fric1", "F_fric2", "f_ee_x", "f_ee_y"):
    raise ImportError(f"LambdaRobot.do_step does not know the input order {[name for name, _ in INPUTS]}")


class LambdaRobot(StatefulSlave):
    units = {**dict(INPUTS), **parameter_units(_ROBOT_SSV, _SENSORS_SSV), "internal_step": "s",
             **dict(OUTPUTS)}
    output_dependencies = {name: [] for name, _ in OUTPUTS}
    state_attributes = ("plant_state", "sensor_state")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.author = "flexlambda"
        self.description = "Flexible parallel lambda robot (one elastic long link), inputs held over a step"
        self.parameters = {}
        self._plant = None  # built when first needed, again after a parameter changed
        self._sensors = None  # built with the plant
        for name in ("robot.ssv", "sensors.ssv"):
            register_parameter_set(self, resource(self, name), self.parameters, on_change=self._invalidate)
        self.parameters["internal_step"] = DEFAULT_INTERNAL_STEP
        self.register_variable(Real("internal_step", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.fixed, start=DEFAULT_INTERNAL_STEP,
                                    getter=lambda: self.parameters["internal_step"],
                                    setter=self._set_internal_step))
        # Inputs and outputs in flat lists (one slice per batched get/set, see StatefulSlave).
        self.input_values = [0.0] * len(INPUTS)
        self.register_real_slots("input_values", [Real(name, causality=Fmi2Causality.input, start=0.0)
                                                  for name, _ in INPUTS], writable=True)
        self.register_real_slots("output_values", [Real(name, causality=Fmi2Causality.output)
                                                   for name, _ in OUTPUTS])

    # -- the plant, built from the parameters the master set -------------------
    def _invalidate(self) -> None:
        self._plant = None
        self.__dict__.pop("output_values", None)  # computed from the new plant when next asked for

    def _set_internal_step(self, value) -> None:
        if value != self.parameters["internal_step"]:
            self.parameters["internal_step"] = value
            self._invalidate()

    def _ensure_plant(self) -> Plant:
        """The plant for the current parameters, at rest in equilibrium at the start point when new."""
        if self._plant is None:
            model = RobotModel(self.parameters)  # refuses an n_modes out of 1..lr_nmax
            x0 = start_state(model, self.parameters)
            self._plant = Plant(model, x0, self.parameters["internal_step"])
            self._sensors = SensorModel(self.parameters, model.n)
            self._refresh()
        return self._plant

    def _refresh(self) -> None:
        # A new list each time: the hosted get of all outputs hands out this very list (StatefulSlave).
        # q, q', r_ee, strain, then the sensor channels: the order of plant_outputs
        plant = self._plant
        self.output_values = plant.one_mode_outputs() + self._sensors.read(plant.time, plant.q, plant.qd)

    @computed_until_assigned
    def output_values(self) -> list[float]:
        """The outputs, asked for before the plant exists (initialization mode); building it assigns them."""
        plant = self._ensure_plant()
        return plant.one_mode_outputs() + self._sensors.read(plant.time, plant.q, plant.qd)

    @property
    def plant_state(self):
        return self._ensure_plant().get_state()

    @plant_state.setter
    def plant_state(self, state) -> None:
        self._ensure_plant().set_state(state)
        self._refresh()

    @property
    def sensor_state(self):
        self._ensure_plant()
        return self._sensors.get_state()

    @sensor_state.setter
    def sensor_state(self, state) -> None:
        self._ensure_plant()
        self._sensors.set_state(state)
        self._refresh()

    # -- FMI ------------------------------------------------------------------
    def exit_initialization_mode(self):
        self._ensure_plant()

    def do_step(self, current_time, step_size):
        u1, u2, F_fric1, F_fric2, f_ee_x, f_ee_y = self.input_values  # the order of PLANT_INPUTS
        plant = self._plant if self._plant is not None else self._ensure_plant()
        plant.advance(step_size, (u1 + F_fric1, u2 + F_fric2), (f_ee_x, f_ee_y))
        # _refresh, inlined: it runs at every step
        self.output_values = plant.one_mode_outputs() + self._sensors.read(plant.time, plant.q, plant.qd)
        return True
