"""Toy slave: y integrates u with a hidden accumulator and a hidden array state.

Its outputs depend on hidden state only (no direct feedthrough) except `yu`, which
passes the input through; `mode` is a String output; `gain` a parameter.
"""
import numpy as np
from pythonfmu import Fmi2Causality, Fmi2Variability, Real, String

from flexlambda.cosim.fmu.slave import StatefulSlave


class Integrator(StatefulSlave):
    units = {"u": "N", "y": "N.s", "yu": "N", "gain": "1"}
    output_dependencies = {"y": [], "yu": ["u"], "mode": []}
    state_attributes = ("memory", "steps")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.u = 0.0
        self.gain = 2.0
        self.y = 0.0
        self.yu = 0.0
        self.mode = "idle"
        self.memory = np.zeros(3)
        self.steps = 0
        self.register_variable(Real("u", causality=Fmi2Causality.input, start=0.0))
        self.register_variable(Real("gain", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.tunable, start=2.0))
        self.register_variable(Real("y", causality=Fmi2Causality.output))
        self.register_variable(Real("yu", causality=Fmi2Causality.output))
        self.register_variable(String("mode", causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        # A hidden, history-dependent state: a replay differs unless it is restored.
        self.memory = np.roll(self.memory, 1)
        self.memory[0] = self.u
        self.steps += 1
        self.y += step_size * self.gain * float(self.memory.mean()) + 1e-3 * self.steps
        self.yu = self.gain * self.u
        self.mode = "running"
        return True
