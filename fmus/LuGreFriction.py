"""LuGreFriction: LuGre friction of the robot's two drives as an FMI 2.0 co-simulation FMU (pythonfmu adapter).

The physics is flexlambda's ``LuGre`` (model/friction.py), which fixes the
convention this FMU follows: doStep(t, h) advances the bristle states over
[t, t + h] with the velocities held at their values at t, and the outputs
after the step are the *average* force on each cart over that step, the held
force that transmits the same impulse. So the outputs after a step do not
depend on velocities set after it: no direct feedthrough. A Gauss-Seidel
master that steps the friction before the plant hands the plant exactly that
impulse; a Jacobi master applies it one step late.

Before the first step there is no step to average over: in initialization
mode the outputs are the instantaneous force for the velocities set then (so
the initial outputs depend on v1, v2), and that value is held until the
first step. Parameters: the bundled friction.ssv (both drives alike).
"""
from pythonfmu import Fmi2Causality, Real

from flexlambda.cosim.fmu.parameter_variables import adapter_resource, parameter_units, register_parameter_set, resource
from flexlambda.cosim.fmu.slave import StatefulSlave, computed_until_assigned
from flexlambda.robot.model.friction import LuGre, LuGreParameters


class LuGreFriction(StatefulSlave):
    units = {"v1": "m/s", "v2": "m/s", "F_fric1": "N", "F_fric2": "N",
             **parameter_units(adapter_resource(__file__, "friction.ssv"))}
    output_dependencies = {"F_fric1": [], "F_fric2": []}
    initial_dependencies = {"F_fric1": ["v1", "sigma0", "sigma1", "sigma2", "Fc", "Fs", "vs", "enabled"],
                            "F_fric2": ["v2", "sigma0", "sigma1", "sigma2", "Fc", "Fs", "vs", "enabled"]}
    state_attributes = ("friction_state",)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.author = "flexlambda"
        self.description = "LuGre friction on both drives; outputs are the step-average force on the carts"
        self.parameters = {}
        self._lugre = None
        register_parameter_set(self, resource(self, "friction.ssv"), self.parameters, on_change=self._invalidate)
        self.v = [0.0, 0.0]
        self.register_real_slots("v", [Real(f"v{i}", causality=Fmi2Causality.input, start=0.0) for i in (1, 2)],
                                 writable=True)
        self.register_real_slots("output_values", [Real(f"F_fric{i}", causality=Fmi2Causality.output)
                                                   for i in (1, 2)])

    def _invalidate(self) -> None:
        self._lugre = None

    def _ensure_lugre(self) -> LuGre:
        if self._lugre is None:
            self._lugre = LuGre(LuGreParameters.from_mapping(self.parameters))  # bristles at rest, z = 0
        return self._lugre

    # The held output after initialization is assigned; until then it follows v.
    @computed_until_assigned
    def output_values(self) -> list[float]:
        """In initialization mode: the instantaneous force for the velocities set now."""
        return self._ensure_lugre().force_on_cart(self.v)

    @property
    def friction_state(self):
        held = self.__dict__.get("output_values")  # None in initialization mode
        return self._ensure_lugre().get_state(), None if held is None else list(held)

    @friction_state.setter
    def friction_state(self, state) -> None:
        z, force = state
        self._ensure_lugre().set_state(z)
        if force is None:
            self.__dict__.pop("output_values", None)
        else:
            self.output_values = list(force)

    def exit_initialization_mode(self):
        self.output_values = self._ensure_lugre().force_on_cart(self.v)

    def do_step(self, current_time, step_size):
        lugre = self._lugre if self._lugre is not None else self._ensure_lugre()
        self.output_values = lugre.step(self.v, step_size)[0]
        return True
