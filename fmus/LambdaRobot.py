"""LambdaRobot: the flexible lambda robot as an FMI 2.0 co-simulation FMU (pythonfmu adapter).

The physics is flexlambda's ``Plant``: each doStep advances it by the step
with the inputs held (cart force = drive force u + friction), in fixed
Runge-Kutta substeps of at most ``internal_step``. Outputs are the state at
the end of the step: no output depends directly on an input.

Parameters: every entry of the bundled robot.ssv (the project's defaults),
plus ``internal_step``. The number of elastic modes fixes the number of
outputs (qe1..qeN, dqe1..dqeN), so it is structural: the FMU is built for
the ``n_modes`` of its robot.ssv, and initialization fails with a reason
when a master sets another value. The model is built once, when
initialization ends, from the parameters the master set.
"""
from pythonfmu import Fmi2Causality, Fmi2Variability, Real

from flexlambda.fmu.parameter_variables import (adapter_resource, declared_parameters, parameter_units,
                                                register_parameter_set, resource)
from flexlambda.fmu.robot_interface import PLANT_INPUTS as INPUTS, plant_outputs as output_names
from flexlambda.fmu.slave import StatefulSlave
from flexlambda.model.plant import Plant, equilibrium_state
from flexlambda.model.robot import RobotModel

DEFAULT_INTERNAL_STEP = 5e-4  # [s]; bench/bench_model.py shows its error against an adaptive reference

# The builder reads the declarations from the class, before an instance exists: the
# modelDescription is written for the mode count of the bundled parameter set.
_ROBOT_SSV = adapter_resource(__file__, "robot.ssv")
BUILD_MODES = int(next(p.start for p in declared_parameters(_ROBOT_SSV) if p.name == "n_modes"))


class LambdaRobot(StatefulSlave):
    units = {**dict(INPUTS), **parameter_units(_ROBOT_SSV), "internal_step": "s", **dict(output_names(BUILD_MODES))}
    output_dependencies = {name: [] for name, _ in output_names(BUILD_MODES)}
    state_attributes = ("plant_state",)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.author = "flexlambda"
        self.description = "Flexible parallel lambda robot (one elastic long link), inputs held over a step"
        self.parameters = {}
        self._plant = None  # built when first needed, again after a parameter changed
        self._out = []
        register_parameter_set(self, resource(self, "robot.ssv"), self.parameters, on_change=self._invalidate)
        self.n_modes = BUILD_MODES
        self.parameters["internal_step"] = DEFAULT_INTERNAL_STEP
        self.register_variable(Real("internal_step", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.fixed, start=DEFAULT_INTERNAL_STEP,
                                    getter=lambda: self.parameters["internal_step"],
                                    setter=self._set_internal_step))
        self.inputs = {name: 0.0 for name, _ in INPUTS}
        for name, _ in INPUTS:
            self.register_variable(Real(name, causality=Fmi2Causality.input, start=0.0,
                                        getter=lambda name=name: self.inputs[name],
                                        setter=lambda v, name=name: self.inputs.__setitem__(name, v)))
        for index, (name, _) in enumerate(output_names(self.n_modes)):
            self.register_variable(Real(name, causality=Fmi2Causality.output,
                                        getter=lambda index=index: self._outputs()[index]))

    # -- the plant, built from the parameters the master set -------------------
    def _invalidate(self) -> None:
        self._plant = None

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
            self._refresh()
        return self._plant

    def _refresh(self) -> None:
        plant = self._plant
        self._out = [*plant.q.tolist(), *plant.qd.tolist(), *plant.r_ee.tolist(), plant.strain]

    def _outputs(self) -> list[float]:
        if self._plant is None:
            self._ensure_plant()  # outputs asked for in initialization mode
        return self._out

    @property
    def plant_state(self):
        return self._ensure_plant().get_state()

    @plant_state.setter
    def plant_state(self, state) -> None:
        self._ensure_plant().set_state(state)
        self._refresh()

    # -- FMI ------------------------------------------------------------------
    def exit_initialization_mode(self):
        self._ensure_plant()

    def do_step(self, current_time, step_size):
        u = self.inputs
        self._ensure_plant().advance(step_size, (u["u1"] + u["F_fric1"], u["u2"] + u["F_fric2"]),
                                     (u["f_ee_x"], u["f_ee_y"]))
        self._refresh()
        return True
