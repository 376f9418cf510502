"""The shipped parameter sets a controller is built from, for the tests that build one."""
from flexlambda.robot.parameters import load_parameter_set


def controller_parameters(**overrides) -> dict:
    """robot.ssv, sensors.ssv, controller.ssv and gains.ssv as shipped, then ``overrides``."""
    return {**load_parameter_set("robot"), **load_parameter_set("sensors"), **load_parameter_set("controller"),
            **load_parameter_set("gains"), **overrides}
