"""The state estimator (control/estimators.py) on what the sensors report.

Open loop under the feedforward (the plant moves along the whole path), the
estimate of every coordinate and rate the laws need stays close to the
plant's, with the default sensors, with exact ones and with a one-sample
delay that the estimator knows of; it is far better than differencing the
strain. The estimate is reproducible, and a rollback through get/set state
replays it.
"""
import numpy as np
import pytest

from flexlambda.cosim.errors import UserError
from flexlambda.robot.control.controllers import build_controller
from flexlambda.robot.model.plant import Plant, equilibrium_state
from flexlambda.robot.model.sensors import SensorModel
from parameter_sets import controller_parameters

H = 1e-3


@pytest.fixture(scope="module")
def params():
    return controller_parameters(controller="ff", measurement="sensors")


def open_loop(params, model, stop=0.8):
    """Plant under the feedforward, the ff controller reading the sensors: (true x, estimated x) per sample."""
    ctrl = build_controller(params, model=model)
    plant = Plant(model, equilibrium_state(model, params["x_ee_start"], params["y_ee_start"]), 5e-4)
    sensors = SensorModel(params)
    true, est = [], []
    for k in range(int(round(stop / H))):
        t = k * H
        u = ctrl.sample(t, sensors.read(t, plant.q, plant.qd))
        true.append(model.state_from(plant.q, plant.qd))
        est.append(model.state_from(ctrl.estimator.q_hat, ctrl.estimator.qd_hat))
        plant.advance(H, u)
    return np.array(true), np.array(est)


def errors(true, est):
    """After the first 20 ms: max |error| of s [m], v [m/s], RMS error of qe [m], qe' [m/s]."""
    e = np.abs(est - true)[20:]
    return e[:, :2].max(), e[:, 3:5].max(), np.sqrt(np.mean(e[:, 2] ** 2)), np.sqrt(np.mean(e[:, 5] ** 2))


def test_the_estimate_follows_the_plant(params, model):
    true, est = open_loop(params, model)
    s, v, qe, qed = errors(true, est)
    print(f"errors: s {s * 1e6:.2f} µm, v {v * 1e3:.2f} mm/s (max), qe {qe * 1e6:.1f} µm, "
          f"qe' {qed * 1e3:.2f} mm/s (RMS)")
    assert s < 1e-6 and v < 1e-3
    # both gauges inverted, sample by sample, are off by 51 µm RMS (0.5 µstrain at 7.0e-3 per m, twice)
    assert qe < 25e-6
    # differencing that over a sample would be off by 72 mm/s RMS
    assert qed < 5e-3


def test_exact_sensors_give_an_exact_estimate(params, model):
    true, est = open_loop({**params, "encoder_resolution": 0.0, "strain_noise": 0.0}, model)
    s, v, qe, qed = errors(true, est)
    assert s < 1e-7 and v < 1e-5 and qe < 1e-6 and qed < 1e-4


def test_a_known_delay_is_predicted_away(params, model):
    true, est = open_loop({**params, "measurement_delay": H}, model)
    s, v, qe, qed = errors(true, est)
    print(f"errors: s {s * 1e6:.2f} µm, v {v * 1e3:.2f} mm/s (max), qe {qe * 1e6:.1f} µm, "
          f"qe' {qed * 1e3:.2f} mm/s (RMS)")
    assert s < 2e-6 and v < 2e-3 and qe < 30e-6 and qed < 6e-3


def test_the_estimate_is_reproducible_and_rolls_back(params, model):
    a = open_loop(params, model, stop=0.3)[1]
    assert np.array_equal(a, open_loop(params, model, stop=0.3)[1])
    ctrl = build_controller(params, model=model)
    sensors = SensorModel(params)
    q, qd = model.expand(equilibrium_state(model, params["x_ee_start"], params["y_ee_start"]))
    for k in range(5):
        ctrl.sample(k * H, sensors.read(k * H, q, qd))
    saved, sensor_state = ctrl.get_state(), sensors.get_state()
    first = [ctrl.sample(k * H, sensors.read(k * H, q, qd)).tolist() + ctrl.estimator.q_hat.tolist()
             for k in range(5, 10)]
    ctrl.set_state(saved)
    sensors.set_state(sensor_state)
    assert [ctrl.sample(k * H, sensors.read(k * H, q, qd)).tolist() + ctrl.estimator.q_hat.tolist()
            for k in range(5, 10)] == first


def test_a_delay_off_the_samples_and_a_missing_reading_are_one_line_errors(params, model):
    with pytest.raises(UserError, match="whole number of samples"):
        build_controller({**params, "measurement_delay": 1.5e-3}, model=model)
    with pytest.raises(UserError, match="sensor reading"):
        build_controller(params, model=model).sample(0.0)
    with pytest.raises(UserError, match="unknown measurement"):
        build_controller({**params, "measurement": "telepathy"}, model=model)


def test_gauges_trusted_less_than_their_noise_get_less_gain(params, model):
    """estimator_gauge_noise above the gauges' noise lowers the filter's gain on the strain."""
    def gain(**over):
        return build_controller({**params, **over}, model=model).estimator.K
    own, less = gain(), gain(estimator_gauge_noise=5e-6)
    assert np.array_equal(gain(estimator_gauge_noise=1e-7), own)  # below the gauges' own noise: no change
    assert np.linalg.norm(less[:, 4:]) < 0.5 * np.linalg.norm(own[:, 4:])
    with pytest.raises(UserError, match="estimator_gauge_noise"):
        gain(estimator_gauge_noise=float("nan"))


def test_the_kernels_filter_step_is_its_numpy_statement(params, model):
    """z = Phi(z, u + d) + K (y - C Phi(z, u + d)[:nx]) with the plant stepper as Phi, to the bit."""
    ctrl = build_controller(params, model=model)
    est = ctrl.estimator
    plant = Plant(model, equilibrium_state(model, params["x_ee_start"], params["y_ee_start"]), 5e-4)
    sensors = SensorModel(params)
    nx = 2 * (2 + model.n)
    predictor = Plant(model, equilibrium_state(model, params["x_ee_start"], params["y_ee_start"]), internal_step=H)
    for k in range(60):
        t = k * H
        y = np.array(sensors.read(t, plant.q, plant.qd))
        z0 = est.z
        u_before = ctrl.u
        u = ctrl.sample(t, y)
        if z0 is not None:
            predictor.x[:] = z0[:nx]
            predictor.advance(H, (u_before[0] + z0[nx], u_before[1] + z0[nx + 1]))
            prior = np.concatenate([predictor.x, z0[nx:]])
            assert np.array_equal(est.z, prior + est.K @ (y - est.C @ prior[:nx])), f"z at t = {t}"
        plant.advance(H, u + np.array([4.0, -3.0]))
