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

from flexlambda.fmu.parameter_variables import register_parameter_set, resource
from flexlambda.fmu.slave import StatefulSlave
from flexlambda.model.plant import Plant, equilibrium_state
from flexlambda.model.robot import RobotModel

INPUTS = (("u1", "N"), ("u2", "N"), ("F_fric1", "N"), ("F_fric2", "N"), ("f_ee_x", "N"), ("f_ee_y", "N"))
ROBOT_PARAMETER_UNITS = {
    "m_cart1": "kg", "m_cart2": "kg", "L1": "m", "xi_mid": "m", "L2": "m", "E": "Pa", "rho": "kg/m3",
    "b": "m", "h": "m", "m_mid": "kg", "m_ee": "kg", "m_short": "kg", "zeta": "1", "xi_gauge": "m",
    "g_y": "m/s2", "x_ee_start": "m", "y_ee_start": "m",
}
DEFAULT_INTERNAL_STEP = 5e-4  # [s]; bench/bench_model.py shows its error against an adaptive reference


def output_names(n_modes: int) -> list[tuple[str, str]]:
    """(name, unit) of the outputs for n elastic modes, in the order of the interfaces spec."""
    qe = [(f"qe{i}", "1") for i in range(1, n_modes + 1)]
    dqe = [(f"dqe{i}", "1/s") for i in range(1, n_modes + 1)]
    return ([("s1", "m"), ("s2", "m"), ("alpha1", "rad"), ("alpha2", "rad")] + qe
            + [("v1", "m/s"), ("v2", "m/s"), ("dalpha1", "rad/s"), ("dalpha2", "rad/s")] + dqe
            + [("x_ee", "m"), ("y_ee", "m"), ("strain", "1")])


# The modelDescription is written for the mode count of the default parameter set
# (the builder reads these declarations from the class, before an instance exists).
BUILD_MODES = 1


class LambdaRobot(StatefulSlave):
    units = {**dict(INPUTS), **ROBOT_PARAMETER_UNITS, "internal_step": "s", **dict(output_names(BUILD_MODES))}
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
        self.n_modes = int(self.parameters["n_modes"])
        if self.n_modes != BUILD_MODES:
            raise ValueError(f"robot.ssv has n_modes = {self.n_modes}, but this adapter declares "
                             f"{BUILD_MODES} modes (BUILD_MODES)")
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
