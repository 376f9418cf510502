"""LambdaRobot: the flexible lambda robot as an FMI 2.0 co-simulation FMU (pythonfmu adapter).

The physics is flexlambda's ``Plant``: each doStep advances it by the step
with the inputs held (cart force = drive force u + friction), in fixed
Runge-Kutta substeps of at most ``internal_step``. Outputs are the state at
the end of the step: no output depends directly on an input.

Outputs after the true state (q, q', r_ee, the strain at gauge 1): the sensor
channels enc_s1, enc_s2, enc_v1, enc_v2, gauge1, gauge2, what the robot's
encoders and strain gauges report (model/sensors.py: quantized, noisy,
optionally delayed; read at the end of every step).

Parameters: every entry of the bundled robot.ssv and sensors.ssv (the
project's defaults), plus ``internal_step``. The number of elastic modes fixes the number of
outputs (qe1..qeN, dqe1..dqeN), so it is structural: the FMU is built for
the ``n_modes`` of its robot.ssv, and initialization fails with a reason
when a master sets another value. The model is built once, when
initialization ends, from the parameters the master set.
"""
from pythonfmu import Fmi2Causality, Fmi2Variability, Real

from flexlambda.cosim.fmu.parameter_variables import (adapter_resource, declared_parameters, parameter_units,
                                                register_parameter_set, resource)
from flexlambda.robot.fmus.interface import PLANT_INPUTS as INPUTS, plant_outputs as output_names
from flexlambda.cosim.fmu.slave import StatefulSlave, computed_until_assigned
from flexlambda.robot.model.plant import Plant, equilibrium_state
from flexlambda.robot.model.robot import RobotModel
from flexlambda.robot.model.sensors import SensorModel

DEFAULT_INTERNAL_STEP = 5e-4  # [s]; bench/bench_model.py shows its error against an adaptive reference

# The builder reads the declarations from the class, before an instance exists: the
# modelDescription is written for the mode count of the bundled parameter set.
_ROBOT_SSV = adapter_resource(__file__, "robot.ssv")
_SENSORS_SSV = adapter_resource(__file__, "sensors.ssv")
BUILD_MODES = int(next(p.start for p in declared_parameters(_ROBOT_SSV) if p.name == "n_modes"))
# do_step unpacks the input list in this order
if tuple(name for name, _ in INPUTS) != ("u1", "u2", "F_fric1", "F_fric2", "f_ee_x", "f_ee_y"):
    raise ImportError(f"LambdaRobot.do_step does not know the input order {[name for name, _ in INPUTS]}")


class LambdaRobot(StatefulSlave):
    units = {**dict(INPUTS), **parameter_units(_ROBOT_SSV, _SENSORS_SSV), "internal_step": "s",
             **dict(output_names(BUILD_MODES))}
    output_dependencies = {name: [] for name, _ in output_names(BUILD_MODES)}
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
        self.n_modes = BUILD_MODES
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
                                                   for name, _ in output_names(self.n_modes)])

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
            if int(self.parameters["n_modes"]) != self.n_modes:
                raise ValueError(f"this FMU was built for n_modes = {self.n_modes}; "
                                 f"n_modes = {self.parameters['n_modes']} needs an FMU built for it")
            model = RobotModel(self.parameters)
            x0 = equilibrium_state(model, self.parameters["x_ee_start"], self.parameters["y_ee_start"])
            self._plant = Plant(model, x0, self.parameters["internal_step"])
            self._sensors = SensorModel(self.parameters, self.n_modes)
            self._refresh()
        return self._plant

    def _refresh(self) -> None:
        # A new list each time: the hosted get of all outputs hands out this very list (StatefulSlave).
        # q, q', r_ee, strain, then the sensor channels: the order of plant_outputs
        plant = self._plant
        self.output_values = plant.outputs.tolist() + self._sensors.read(plant.time, plant.q, plant.qd)

    @computed_until_assigned
    def output_values(self) -> list[float]:
        """The outputs, asked for before the plant exists (initialization mode); building it assigns them."""
        plant = self._ensure_plant()
        return plant.outputs.tolist() + self._sensors.read(plant.time, plant.q, plant.qd)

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
        self.output_values = plant.outputs.tolist() + self._sensors.read(plant.time, plant.q, plant.qd)
        return True
