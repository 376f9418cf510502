"""A pythonfmu slave whose methods all live here, not in the adapter module (see Thin.py)."""
from pythonfmu import Fmi2Causality, Fmi2Slave, Real


class ThinBase(Fmi2Slave):
    units = {"u": "m", "y": "m"}
    output_dependencies = {"y": []}

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.u = 1.0
        self.y = 0.0
        self.register_variable(Real("u", causality=Fmi2Causality.input, start=1.0))
        self.register_variable(Real("y", causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        self.y += self.u * step_size
        return True
