"""EndEffectorLoad: the external force on the end-effector, eq. (19)-(20), as an FMI 2.0 co-simulation FMU.

The physics is flexlambda's ``ee_force`` / ``ee_force_average``
(model/loads.py, computed by the kernel's loads.c). A source has no inputs; what it outputs after a step is
chosen like the friction's (model/friction.py): doStep(t, h) makes the
outputs the *mean* force over [t, t + h], the held force with the impulse of
the true one over that step. A Gauss-Seidel master that steps the load
before the plant applies exactly that impulse during the step (a
sinusoid sampled at the step start would lag by half a step). Before the
first step the outputs are the force at the start time. Parameters: the
bundled load.ssv.
"""
from pythonfmu import Fmi2Causality, Real

from flexlambda.cosim.fmu.parameter_variables import adapter_resource, parameter_units, register_parameter_set, resource
from flexlambda.cosim.fmu.slave import StatefulSlave, computed_until_assigned
from flexlambda.robot.model.loads import EEForceParameters, ee_force, ee_force_average


class EndEffectorLoad(StatefulSlave):
    units = {"f_ee_x": "N", "f_ee_y": "N", **parameter_units(adapter_resource(__file__, "load.ssv"))}
    output_dependencies = {"f_ee_x": [], "f_ee_y": []}
    state_attributes = ("force",)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.author = "flexlambda"
        self.description = "External EE force of eq. (19)-(20); outputs are its mean over the last step"
        self.parameters = {}
        self._load = None
        register_parameter_set(self, resource(self, "load.ssv"), self.parameters, on_change=self._invalidate)
        self.register_real_slots("output_values", [Real(name, causality=Fmi2Causality.output)
                                                   for name in ("f_ee_x", "f_ee_y")])

    def _invalidate(self) -> None:
        self._load = None

    def _parameters(self) -> EEForceParameters:
        if self._load is None:
            self._load = EEForceParameters.from_mapping(self.parameters)
        return self._load

    # Each step assigns its outputs; before the first one they are computed.
    @computed_until_assigned
    def output_values(self) -> list[float]:
        """Before the first step: the force at the start time."""
        return list(ee_force(self.time, self._parameters()))

    @property
    def force(self) -> list[float] | None:
        """The outputs after the last step; None before the first one (the saved state)."""
        return self.__dict__.get("output_values")

    @force.setter
    def force(self, value) -> None:
        if value is None:
            self.__dict__.pop("output_values", None)
        else:
            self.output_values = list(value)

    def do_step(self, current_time, step_size):
        load = self._load if self._load is not None else self._parameters()
        self.output_values = list(ee_force_average(current_time, step_size, load))
        return True
