"""Controller: feedforward + position controller + disturbance observer as an FMI 2.0 co-simulation FMU.

The control laws are flexlambda's (control/controllers.py; each sample is
one call of the kernel's controller block); this adapter only samples. The controller runs at its own ``sample_time`` Ts on what its
``measurement`` parameter names: ``sensors``, the sensor channels enc_s1,
enc_s2, enc_v1, enc_v2, gauge1, gauge2 through the state estimator
(control/estimators.py); ``ideal``, the plant's exact coordinates s1..dqeN
(inputs that a real robot does not have). The command is limited to u_max.
doStep(t, h) samples the inputs (their values at t) and computes u for every
sample instant k*Ts in [t, t + h) (h may span several samples; the later
ones see the same held measurements); the outputs after the step are the u,
d_hat of the last of them, the value the drives hold during the step. So no
output depends directly on an input: a Gauss-Seidel master that steps the
controller before the plant reproduces the sampled loop exactly, a Jacobi
master adds one sample of delay. A step without a sample instant leaves u
unchanged. x_ee_d, y_ee_d, strain_d are the desired values at the end of the
step (t + h), to compare with the plant's outputs at that time. Before the
first step u = d_hat = 0.

Parameters: the bundled robot.ssv (the controller's model), sensors.ssv
(what its estimator assumes of the sensors), controller.ssv (which
controller, sample time, trajectory, feedforward horizon, drive limit,
measurement, the estimator's noise model) and gains.ssv. The controller and
its feedforward are built once, when initialization ends. The feedforward of
the default parameters ships in resources/feedforward (pre-computed by
``flexlambda build``); other parameters compute theirs once and cache it
there for the FMU's lifetime.
"""
import math
from pathlib import Path

import numpy as np
from pythonfmu import Fmi2Causality, Real

from flexlambda.robot.control.controllers import build_controller
from flexlambda.cosim.fmu.parameter_variables import (adapter_resource, declared_parameters, parameter_units,
                                                register_parameter_set, resource)
from flexlambda.robot.fmus.interface import CONTROLLER_OUTPUTS, controller_inputs
from flexlambda.robot.fmus.start_values import controller_start_values
from flexlambda.cosim.fmu.slave import StatefulSlave, computed_until_assigned
from flexlambda.robot.model.robot import RobotModel

PARAMETER_FILES = ("robot.ssv", "sensors.ssv", "controller.ssv", "gains.ssv")
FEEDFORWARD_CACHE = "feedforward"  # folder in the resources

_FILES = [adapter_resource(__file__, name) for name in PARAMETER_FILES]
BUILD_MODES = int(next(p.start for p in declared_parameters(_FILES[0]) if p.name == "n_modes"))


class Controller(StatefulSlave):
    units = {**dict(controller_inputs(BUILD_MODES)), **dict(CONTROLLER_OUTPUTS), **parameter_units(*_FILES)}
    output_dependencies = {name: [] for name, _ in CONTROLLER_OUTPUTS}
    state_attributes = ("controller_state", "held")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.author = "flexlambda"
        self.description = "Sampled controller (ff, fl, nlc, nlc-dob, nlc-mdob) on the robot's coordinates"
        self.parameters = {}
        self._robot_names = []
        self._controller = None
        for name in PARAMETER_FILES:
            before = set(self.parameters)
            declared = register_parameter_set(self, resource(self, name), self.parameters,
                                              on_change=self._invalidate)
            twice = before & {item.name for item in declared}
            if twice:
                raise ValueError(f"{name} repeats the parameter(s) {', '.join(sorted(twice))}")
            if name == "robot.ssv":
                self._robot_names = [item.name for item in declared]
        self.n_modes = BUILD_MODES
        names = [name for name, _ in controller_inputs(BUILD_MODES)]
        # q, q', then the sensor channels, in flat lists (one slice per batched get/set, see StatefulSlave);
        # before a master sets them: the robot at rest in its start pose (the bundled parameters)
        at_rest = controller_start_values({**self.parameters, "n_modes": BUILD_MODES}, BUILD_MODES)
        self.measured = list(at_rest)
        self._sampled = np.zeros(len(names))  # the inputs as do_step samples them
        nq = self.n_modes + 4
        self._sampled_q, self._sampled_qd = self._sampled[:nq], self._sampled[nq:2 * nq]
        self._sampled_y = self._sampled[2 * nq:]
        self.register_real_slots("measured", [Real(name, causality=Fmi2Causality.input, start=value)
                                              for name, value in zip(names, at_rest)], writable=True)
        # u1, u2, d_hat1, d_hat2 (held over the last step); x_ee_d, y_ee_d, strain_d (at its end)
        self.held = [0.0] * 4
        self.desired = [0.0] * 3
        self.register_real_slots("output_values", [Real(name, causality=Fmi2Causality.output)
                                                   for name, _ in CONTROLLER_OUTPUTS])

    # -- the controller, built from the parameters the master set ----------------
    def _invalidate(self) -> None:
        self._controller = None
        self.__dict__.pop("output_values", None)  # computed again, from the new controller

    def _ensure_controller(self):
        if self._controller is None:
            if int(self.parameters["n_modes"]) != self.n_modes:
                raise ValueError(f"this FMU was built for n_modes = {self.n_modes}; "
                                 f"n_modes = {self.parameters['n_modes']} needs an FMU built for it")
            # The model from the robot's parameters alone: they (not the gains or the
            # controller's name) key the feedforward cache.
            model = RobotModel({name: self.parameters[name] for name in self._robot_names})
            cache = Path(self.resources) / FEEDFORWARD_CACHE if self.resources else False
            self._controller = build_controller(dict(self.parameters), model=model, cache=cache)
            self.desired = list(self._controller.desired(self.time))
        return self._controller

    # Each step assigns the outputs; before the first one (initialization mode, or
    # after a state was restored) they are computed from what is held.
    @computed_until_assigned
    def output_values(self) -> list[float]:
        if self._controller is None:
            self._ensure_controller()
        return self.held + self.desired

    @property
    def controller_state(self):
        return self._ensure_controller().get_state(), list(self.desired)

    @controller_state.setter
    def controller_state(self, state) -> None:
        inner, desired = state
        self._ensure_controller().set_state(inner)
        self.desired = list(desired)
        self.__dict__.pop("output_values", None)  # computed from the restored values until the next step

    # -- FMI ------------------------------------------------------------------
    def exit_initialization_mode(self):
        self._ensure_controller()

    def do_step(self, current_time, step_size):
        ctrl = self._controller if self._controller is not None else self._ensure_controller()
        Ts = ctrl.h
        # sample instants k*Ts in [t, t + h), with round-off slack on both ends
        first = math.ceil(current_time / Ts - 1e-6)
        end = math.ceil((current_time + step_size) / Ts - 1e-6)
        if first < end:
            # a copy of the inputs at t: they may change before the next step (the
            # controllers copy what they keep of q and qd, so one buffer will do)
            self._sampled[:] = self.measured
            q, qd, y = self._sampled_q, self._sampled_qd, self._sampled_y
            for k in range(first, end):
                u = ctrl.sample(k * Ts, y, q, qd)
            self.held = u.tolist() + ctrl.d_hat.tolist()
        self.desired = list(ctrl.desired(current_time + step_size))
        self.output_values = self.held + self.desired
        return True

