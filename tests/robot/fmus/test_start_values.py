"""The Controller FMU's input start values: the plant at rest, computed once per parameter set."""
from flexlambda.robot.fmus import start_values
from flexlambda.robot.fmus.interface import controller_inputs
from flexlambda.robot.study.system import component_parameters


def test_the_start_values_are_the_plant_at_rest_and_kept_per_parameter_set(monkeypatch):
    params = {**component_parameters("undisturbed", "nlc")["controller"], "n_modes": 1}
    first = start_values.controller_start_values(params, 1)
    at_rest = start_values.signals_at_rest(params)
    assert first == [at_rest[name] for name, _ in controller_inputs(1)]
    computed = []
    monkeypatch.setattr(start_values, "signals_at_rest", lambda p: computed.append(1) or at_rest)
    again = start_values.controller_start_values(params, 1)
    assert again == first and computed == []  # kept
    again[0] = 1e9  # the caller's copy
    assert start_values.controller_start_values(params, 1) == first
    moved = {**params, "x_ee_start": params["x_ee_start"] + 0.01}
    start_values.controller_start_values(moved, 1)
    assert computed == [1]  # another parameter set is computed
    start_values.controller_start_values({**params, "odd": [1.0]}, 1)  # a value that is no key
    assert computed == [1, 1]
