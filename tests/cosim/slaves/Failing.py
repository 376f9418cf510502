"""A slave whose do_step raises once t > 0.25: the path on which pythonfmu 0.7.0 double-frees."""
from pythonfmu import Fmi2Causality, Real

from flexlambda.cosim.fmu.slave import StatefulSlave


class Failing(StatefulSlave):
    units = {"y": "s"}
    output_dependencies = {"y": []}

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.y = 0.0
        self.register_variable(Real("y", causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        if current_time > 0.25:
            raise RuntimeError("deliberate failure")
        self.y = current_time + step_size
        return True
