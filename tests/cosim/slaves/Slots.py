"""Toy slave whose reals live in slot lists (StatefulSlave's batched get/set), with failures on demand.

After a step at t the outputs are y_i = u_i + i + t (i = 1, 2, 3) and c = u1 + u2 + u3;
before the first step y_i = 10 u_i and c = 0. ``fail`` (tunable) makes a call raise:
1 the get of y, 2 a set of part of the inputs, 3 the next step.
"""
from pythonfmu import Fmi2Causality, Fmi2Variability, Integer, Real

from flexlambda.cosim.fmu.slave import StatefulSlave, computed_until_assigned


class Slots(StatefulSlave):
    units = {"u1": "1", "u2": "1", "u3": "1", "y1": "1", "y2": "1", "y3": "1", "c": "1"}
    output_dependencies = {"y1": [], "y2": [], "y3": [], "c": []}

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.fail = 0
        self.c = 0.0  # a real outside the slot lists: batches that mix both
        self.inputs = [0.0, 0.0, 0.0]
        self.register_variable(Integer("fail", causality=Fmi2Causality.parameter,
                                       variability=Fmi2Variability.tunable, setter=self._set_fail))
        self.register_real_slots("inputs", [Real(f"u{i}", causality=Fmi2Causality.input, start=0.0)
                                            for i in (1, 2, 3)], writable=True)
        self.register_real_slots("outputs", [Real(f"y{i}", causality=Fmi2Causality.output) for i in (1, 2, 3)])
        self.register_variable(Real("c", causality=Fmi2Causality.output))

    def _set_fail(self, value) -> None:
        self.fail = value
        if value == 1:
            self.__dict__.pop("outputs", None)  # computed again, and computing them raises
        if value == 2:
            self.inputs = None  # a set of part of the list then fails; one of all of it replaces it

    @computed_until_assigned
    def outputs(self) -> list[float]:
        if self.fail == 1:
            raise RuntimeError("deliberate get failure")
        return [10.0 * u for u in self.inputs]

    def do_step(self, current_time, step_size):
        if self.fail == 3:
            raise RuntimeError("deliberate step failure")
        t = current_time + step_size
        self.outputs = [u + i + t for i, u in enumerate(self.inputs, start=1)]
        self.c = sum(self.inputs)
        return True
