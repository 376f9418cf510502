"""Outputs the VERSION of the bundled flexlambda.toyversion module (written by the test)."""
from pythonfmu import Fmi2Causality, Real

from flexlambda.cosim.fmu.slave import StatefulSlave
from flexlambda.toyversion import VERSION


class Versioned(StatefulSlave):
    units = {"bundled": "1"}
    output_dependencies = {"bundled": []}

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.bundled = float(VERSION)
        self.register_variable(Real("bundled", causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        return True
