"""nlc-kf (control/nlc_kf.py, control/disturbance_model.py, kernel/disturbance_filter.c).

The kernel's correction is its numpy statement; the filter's design is
stable and its modal input is the generalized force it stands for; the
filter learns a constant EE force that the plant feels, as its cart and modal
parts, on the sensors; the closed loop (reference, sensors) tracks the
undisturbed task within the drive limit, and a rollback through get/set state
replays a sample bit for bit.
"""
import numpy as np
import pytest

from flexlambda.cosim.errors import UserError
from flexlambda.robot.control.controllers import build_controller
from flexlambda.robot.control.disturbance_model import weights_from
from flexlambda.robot.model.native import address, load
from flexlambda.robot.model.plant import Plant, equilibrium_state
from flexlambda.robot.model.sensors import SensorModel
from parameter_sets import controller_parameters

H = 1e-3


@pytest.fixture(scope="module")
def params():
    return controller_parameters(controller="nlc-kf", measurement="sensors")


@pytest.fixture(scope="module")
def controller(params, model):
    return build_controller(params, model=model)


def test_kernel_correction_is_its_numpy_statement():
    rng = np.random.default_rng(3)
    nz, ny, nx = 13, 6, 6
    C, K = rng.normal(size=(ny, nx)), rng.normal(size=(nz, ny))
    block = np.concatenate([[nz, ny, nx], C.ravel(), K.ravel()])
    y, z = rng.normal(size=ny), rng.normal(size=nz)
    expected = z + K @ (y - C @ z[:nx])
    assert load().lr_kf_correct(address(block), address(y), address(z)) == 0
    np.testing.assert_allclose(z, expected, rtol=1e-13, atol=1e-13)
    too_big = np.concatenate([[100, ny, nx], np.zeros(100 * ny + ny * nx)])
    assert load().lr_kf_correct(address(too_big), address(y), address(np.zeros(100))) == -1


def test_the_modal_input_is_the_generalized_force_it_stands_for(controller, model):
    """applied() turns [d, e, s] into cart and EE forces whose generalized force is [d + (JT)^T s, e + ...]."""
    f = controller.filter
    q = model.expand(equilibrium_state(model, -0.7, -0.4))[0]
    f.z[f.nx:] = [2.0, -3.0, 0.7, 0.2, -0.1, 0.0, 0.0]
    f.map = f.ee_and_map(q)
    F, f_ee = f.applied(np.array([1.0, 4.0]))
    JTt = f.map
    generalized = JTt @ np.array(f_ee)
    generalized[:2] += F
    expected = JTt @ np.array([0.2, -0.1])
    expected[:2] += np.array([1.0, 4.0]) + [2.0, -3.0]
    expected[2] += 0.7
    np.testing.assert_allclose(generalized, expected, rtol=1e-10, atol=1e-10)
    f.z[:] = 0.0


def test_the_filter_learns_a_constant_ee_force_on_the_sensors(params, model):
    """At rest, a constant EE force on the plant, the carts held stiffly: on average over the
    last 0.3 s the filter's estimate [d, e] is the force's generalized force J^T f."""
    ctrl = build_controller(params, model=model)
    x0 = equilibrium_state(model, params["x_ee_start"], params["y_ee_start"])
    plant = Plant(model, x0, 5e-4)
    sensors = SensorModel(params)
    f_ee = np.array([1.0, -1.0])
    hold = np.zeros(2)
    estimates, truths = [], []
    for k in range(600):
        ctrl.filter.estimate(sensors.read(k * H, plant.q, plant.qd), hold)
        if k >= 300:
            estimates.append(ctrl.filter.disturbance[:3].copy())
            truths.append(ctrl.filter.ee_and_map(plant.q) @ f_ee)
        hold = -3e4 * (plant.q[:2] - x0[:2]) - 600 * plant.qd[:2]
        plant.advance(H, hold, f_ee)
    np.testing.assert_allclose(np.mean(estimates, axis=0), np.mean(truths, axis=0), atol=0.2)


def test_bad_filter_parameters_are_refused(params):
    with pytest.raises(UserError, match="kf_load_drift"):
        weights_from({k: v for k, v in params.items() if k != "kf_load_drift"})
    with pytest.raises(UserError, match="positive"):
        weights_from({**params, "kf_sine_drift": -1.0})


@pytest.mark.slow
def test_closed_loop_on_the_sensors_tracks_within_the_limit_and_replays(params, model):
    ctrl = build_controller(params, model=model)
    plant = Plant(model, equilibrium_state(model, params["x_ee_start"], params["y_ee_start"]), 5e-4)
    sensors = SensorModel(params)
    worst, peak, saved = 0.0, 0.0, None
    for k in range(800):
        t = k * H
        y = sensors.read(t, plant.q, plant.qd)
        if k == 400:
            saved = (ctrl.get_state(), list(y))
        u = ctrl.sample(t, y)
        if k == 400:
            u_first = u.copy()
        peak = max(peak, np.abs(u).max())
        plant.advance(H, u)
        xd, yd, _ = ctrl.desired(t + H)
        worst = max(worst, float(np.hypot(plant.r_ee[0] - xd, plant.r_ee[1] - yd)))
    assert worst < 0.5e-3
    assert peak <= ctrl.u_max
    state, y = saved
    ctrl.set_state(state)
    np.testing.assert_array_equal(ctrl.sample(0.4, y), u_first)
