"""Driving a Component by hand in tests: value references by name, and the FMI start-up sequence."""


def vr(component, *names):
    """The value references of ``names`` in ``component``."""
    return [component.variables[n].value_reference for n in names]


def initialize(component, parameters=None):
    """Instantiate, set the Real ``parameters``, and run the initialization at t = 0."""
    component.instantiate()
    if parameters:
        component.set_real(vr(component, *parameters), list(parameters.values()))
    component.setup_experiment(0.0)
    component.enter_initialization_mode()
    component.exit_initialization_mode()
