"""The kernel's coupled span (model/coupled.py) against the Python steps it stands for, to the bit."""
import numpy as np
import pytest

from flexlambda.robot.model.coupled import CoupledPlant
from flexlambda.robot.model.friction import LuGre, LuGreParameters
from flexlambda.robot.model.loads import EEForceParameters, ee_force_average
from flexlambda.robot.model.plant import Plant, start_state
from flexlambda.robot.model.robot import RobotModel
from flexlambda.robot.study.system import component_parameters

DT = 1e-4


def _parts(scenario="combined", **load):
    params = component_parameters(scenario, "nlc-dob")
    model = RobotModel(params["plant"])
    friction_p = LuGreParameters.from_mapping(params["friction"])
    load_p = EEForceParameters.from_mapping({**params["load"], **load})
    return model, params["plant"], friction_p, load_p


def _python_substeps(plant, friction, load_p, start, count, u, F_fric):
    """The reference's substeps as Python steps them (its loop before the span)."""
    f_ee = np.zeros(2)
    for i in range(start, start + count):
        t = i * DT
        if friction is not None:
            F_fric = np.array(friction.step(plant.qd[:2], DT)[0])
        f_ee = np.array(ee_force_average(t, DT, load_p)) if load_p is not None else np.zeros(2)
        plant.advance(DT, u + F_fric, f_ee)
    return F_fric, f_ee


@pytest.mark.parametrize("with_friction, with_load", [(True, True), (True, False), (False, True), (False, False)])
def test_a_span_gives_the_python_steps_numbers_to_the_bit(with_friction, with_load):
    model, plant_p, friction_p, load_p = _parts(t_on=0.0, t_m=0.0)
    # carts moving and the load on from the start: friction and load both act in every span
    x0 = start_state(model, plant_p)
    a, b = Plant(model, x0, 5e-4), Plant(model, x0, 5e-4)
    fa = LuGre(friction_p) if with_friction else None
    fb = LuGre(friction_p) if with_friction else None
    span = CoupledPlant(b, fb, load_p if with_load else None)
    F_fric = np.array(fa.force_on_cart(a.qd[:2])) if with_friction else np.zeros(2)
    assert np.array_equal(span.F_fric, F_fric)
    rng = np.random.default_rng(3)
    start = 0
    for count in (10, 10, 3, 7, 10, 1, 10, 10):
        u = rng.normal(0.0, 40.0, 2)
        F_fric, f_ee = _python_substeps(a, fa, load_p if with_load else None, start, count, u, F_fric)
        span.advance(start, count, DT, u)
        start += count
        assert np.array_equal(a.outputs, b.outputs)
        assert np.array_equal(a.x, b.x)
        assert a.time == b.time
        assert np.array_equal(span.F_fric, F_fric) and np.array_equal(span.f_ee, f_ee)
        if with_friction:
            assert fa.z == fb.z
    assert np.abs(a.qd[:2]).max() > 1e-3  # the carts moved: the friction slid
    if with_load:
        assert np.abs(span.f_ee).max() > 0.1


def test_a_mechanism_that_cannot_close_is_reported_with_its_time():
    model, plant_p, friction_p, load_p = _parts()
    plant = Plant(model, start_state(model, plant_p), 5e-4)
    span = CoupledPlant(plant, None, None)
    with pytest.raises(RuntimeError, match="cannot close at t = "):
        for k in range(2000):
            span.advance(10 * k, 10, DT, (3e4, -3e4))  # drives the carts apart until the links cannot reach


def test_the_rigid_ee_of_a_batch_is_that_of_each_configuration():
    model, *_ = _parts()
    s1, s2 = np.linspace(-0.30, -0.45, 7), np.linspace(-0.85, -1.0, 7)
    q, expected = np.zeros(model.nq), np.empty((7, 2))
    for k, (a, b) in enumerate(zip(s1, s2)):
        q[0], q[1] = a, b
        q[2], q[3] = model.assemble(a, b)
        expected[k] = model.ee(q)[0]
    assert np.array_equal(model.rigid_ee(s1, s2), expected)
    with pytest.raises(ValueError, match="cannot close for s1="):
        model.rigid_ee([0.0, 5.0], [0.0, -5.0])


def test_the_friction_must_act_on_the_two_carts():
    model, plant_p, friction_p, _ = _parts()
    plant = Plant(model, start_state(model, plant_p), 5e-4)
    with pytest.raises(ValueError, match="2 carts"):
        CoupledPlant(plant, LuGre(friction_p, n_drives=3), None)
