"""The co-simulation of the robot converges to the monolithic reference as the step shrinks.

Both couplings hold every input over a communication step, so the deviation
falls at first order: for Gauss-Seidel (the sampled controller stepped before
the plant, no delay) it is the plant-friction-load coupling alone; Jacobi adds a
one-step delay to every loop. The controller samples every 1 ms, so the steps
compared are 1, 0.5 and 0.25 ms (a 2 ms step would change the controller
itself: it would sample every other millisecond).
"""
import numpy as np
import pytest

from flexlambda.robot.study.cosim_profile import robot_cosimulate
from flexlambda.robot.study.reference import run_reference
from flexlambda.robot.study.system import component_parameters

STEPS = (1e-3, 5e-4, 2.5e-4)
STOP = 0.5  # through the step of the EE force and most of the motion


@pytest.fixture(scope="module")
def reference():
    ref = run_reference(component_parameters("combined", "nlc-dob"), step=STEPS[-1], stop=STOP)
    return ref.columns


def deviations(robot_build, reference, algorithm):
    out = []
    for h in STEPS:
        r = robot_cosimulate(robot_build / "LambdaRobot.ssp", scenario="combined", controller="nlc-dob", step=h,
                             stop=STOP, algorithm=algorithm)
        k = np.round(r.column("time") / STEPS[-1]).astype(int)
        out.append(np.hypot(r.column("x_ee") - reference["x_ee"][k], r.column("y_ee") - reference["y_ee"][k]).max())
    return np.array(out)


@pytest.mark.slow
@pytest.mark.parametrize("algorithm, at_1ms", [("gauss-seidel", 5e-5), ("jacobi", 0.5e-3)])
def test_deviation_from_the_reference_falls_at_first_order(robot_build, reference, algorithm, at_1ms):
    dev = deviations(robot_build, reference, algorithm)
    orders = np.log2(dev[:-1] / dev[1:])
    print(f"{algorithm}: deviation {dev * 1e3} mm, observed orders {orders}")
    assert dev[0] < at_1ms
    assert np.all((orders > 0.7) & (orders < 1.6)), orders
