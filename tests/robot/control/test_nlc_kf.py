"""nlc-kf (control/nlc_kf.py, control/disturbance_model.py, kernel/disturbance_filter.c).

The kernel's correction is its numpy statement; the filter's design is
stable and its modal input is the generalized force it stands for; the
filter learns a constant EE force that the plant feels, as its cart and modal
parts, on the sensors, and the estimate hook reports it from the block's
state; the controller block's nlc-kf step gives what the former numpy
statement of the sample gave, bit for bit, on recorded closed-loop inputs;
the closed loop (reference, sensors) tracks the undisturbed task within the
drive limit, and a rollback through get/set state replays a sample bit for bit.
"""
import numpy as np
import pytest

from flexlambda.cosim.errors import UserError
from flexlambda.robot.control.controllers import build_controller
from flexlambda.robot.control.design import DESIGN
from flexlambda.robot.control.disturbance_model import oscillator, weights_from
from flexlambda.robot.control.nlc_kf import NlcKalman
from flexlambda.robot.model.native import address, load
from flexlambda.robot.model.plant import Plant, equilibrium_state
from flexlambda.robot.model.sensors import SensorModel
from parameter_sets import controller_parameters

H = 1e-3


@pytest.fixture(scope="module")
def params():
    return controller_parameters(controller="nlc-kf", measurement="sensors")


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
    estimates, hooks, truths = [], [], []
    for k in range(600):
        ctrl.filter.estimate(sensors.read(k * H, plant.q, plant.qd), hold)
        if k >= 300:
            estimates.append(ctrl.filter.disturbance[:3].copy())
            hooks.append(ctrl.disturbance_estimate())
            truths.append(ctrl.filter.ee_and_map(plant.q) @ f_ee)
        hold = -3e4 * (plant.q[:2] - x0[:2]) - 600 * plant.qd[:2]
        plant.advance(H, hold, f_ee)
    np.testing.assert_allclose(np.mean(estimates, axis=0), np.mean(truths, axis=0), atol=0.2)
    # the hook: the whole estimate, [d, e] and the sine's (J T)^T s, on p = [s1, s2, qe]
    assert np.shape(hooks[-1]) == (2 + model.n,)
    np.testing.assert_allclose(np.mean(hooks, axis=0), np.mean(truths, axis=0), atol=0.2)
    # ... read from the block's state: another controller given these bytes reports the same
    other = build_controller(params, model=model)
    assert not np.array_equal(other.disturbance_estimate(), hooks[-1])
    other.block.set_state(ctrl.block.get_state())
    assert np.array_equal(other.disturbance_estimate(), hooks[-1])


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


class FormerFilter:
    """DisturbanceFilter's sample as control/nlc_kf.py stated it in numpy around the kernel's plant
    stepper and correction, before the step moved into the controller block; the design is the new
    filter's (K, C)."""

    def __init__(self, new, params, coordinate_map):
        model, h = new.model, new.h
        self.model, self.h, self.gauges, self.nx = model, h, new.gauges, new.nx
        self._coordinate_map = coordinate_map
        self.block = np.ascontiguousarray(np.concatenate([[new.nz, 6, new.nx], new.C.ravel(), new.K.ravel()]))
        self._sine = oscillator(weights_from(params)["omega"], h)
        self._gauge_inverse = np.linalg.pinv(self.gauges)
        x0 = equilibrium_state(model, *DESIGN["pose"])
        self._plant = Plant(model, x0, internal_step=h)
        self.z = np.zeros(new.nz)
        self.y = np.zeros(6)
        self._addresses = (address(self.block), address(self.y), address(self.z))
        self.started = False
        self.map = self.ee_and_map(model.expand(x0)[0])

    @property
    def disturbance(self):
        return self.z[self.nx:]

    def ee_and_map(self, q):
        _, J, _ = self.model.ee(q)
        return (J @ self._coordinate_map(q)).T

    def applied(self, u):
        n, w, JTt = self.model.n, self.disturbance, self.map
        A = JTt[2:]
        f = A.T @ np.linalg.solve(A @ A.T, w[2:2 + n]) + w[2 + n:4 + n]
        F = u + w[:2] - JTt[:2] @ (f - w[2 + n:4 + n])
        return (F[0], F[1]), (f[0], f[1])

    def estimate(self, y, u_last):
        nx, m = self.nx, 2 + self.model.n
        self.y[:] = y
        z = self.z
        if not self.started:
            z[:] = 0.0
            z[:2], z[m:m + 2] = self.y[:2], self.y[2:4]
            z[2:m] = self._gauge_inverse @ self.y[4:]
            self.started = True
        else:
            plant, w = self._plant, self.disturbance
            plant.x[:] = z[:nx]
            F, f = self.applied(np.asarray(u_last, float))
            plant.advance(self.h, F, f)
            z[:nx] = plant.x
            w[-4:] = self._sine @ w[-4:]
            assert load().lr_kf_correct(*self._addresses) == 0
        q, qd = self.model.expand(z[:nx])
        self.map = self.ee_and_map(q)
        return q, qd


class FormerNlcKalman(NlcKalman):
    """NlcKalman's sample and law as they were stated in Python (on FormerFilter), over the class's
    helpers and its block's load filter, u and d_hat."""

    kind = "nlc-kf, as formerly stated in Python"

    def __init__(self, model, traj, params, **kwargs):
        super().__init__(model, traj, params, **kwargs)
        observer = self.observer
        self.former = FormerFilter(self.filter, params, lambda q: observer.coordinate_map(model.constraint(q)[1]))
        self._select = np.r_[0, 1, 4:model.nq]
        self._load_estimate = np.zeros(2 + model.n)

    def sample(self, t, y=None, q=None, qd=None):
        if self.measurement == "ideal":
            eps = self.former.gauges @ np.asarray(q[4:], float)
            y = (q[0], q[1], qd[0], qd[1], *eps)
        q_hat, qd_hat = self.former.estimate(y, self.u)
        return self.update(t, q_hat, qd_hat)

    def update(self, t, q, qd):
        k = int(round(t / self.h))
        n, w = self.model.n, self.former.disturbance
        self._load_estimate[2:] = w[2:2 + n]
        ref = self._buffers.load_reference(self._reference_address(t, k), self._path(t, k), self._load_address,
                                           address(self._load_estimate))
        known = self.d_load.copy()
        known[:2] += w[:2]
        known += self.former.map @ w[2 + n:4 + n]
        self.observer.force[self._select] = known
        u1, u2 = self._buffers.nlc_law(q, qd, ref, self._gains_address, Q_address=self.observer.force_address)[:2]
        h1, h2 = self._hold(k)
        self.u = self.limit(u1 + h1, u2 + h2)
        self.d_hat = w[:2].copy()
        return self.u


@pytest.mark.parametrize("measurement", ["ideal", "sensors"])
def test_the_blocks_step_is_the_former_python_statement(params, model, measurement):
    """Closed loop on the plant (a cart force and an EE force step on it) and its sensors, the block's
    controller driving: fed the same recorded inputs, the former statement gives its u, d_hat, load
    filter, filter state and map bit for bit, also for the law alone off the samples."""
    p = {**params, "measurement": measurement, "u_max": 60.0}
    block_side = build_controller(p, model=model)
    former = FormerNlcKalman(model, block_side.traj, p, flexible=block_side.flexible)
    plant = Plant(model, equilibrium_state(model, params["x_ee_start"], params["y_ee_start"]), 5e-4)
    sensors = SensorModel(params)
    peak = 0.0
    for k in range(250):
        t = k * H
        y = sensors.read(t, plant.q, plant.qd)
        u = block_side.sample(t, y, plant.q, plant.qd)
        assert np.array_equal(former.sample(t, y, plant.q, plant.qd), u), f"u at t = {t}"
        if k % 50 == 7:  # the law alone, off the samples
            t_off = t + 0.37 * H
            assert np.array_equal(former.update(t_off, plant.q, plant.qd), block_side.update(t_off, plant.q, plant.qd))
        assert np.array_equal(former.d_hat, block_side.d_hat)
        assert np.array_equal(former.d_load, block_side.d_load)
        assert np.array_equal(former.former.z, block_side.filter.z)
        assert np.array_equal(former.former.map, block_side.filter.map)
        peak = max(peak, np.abs(u).max())
        plant.advance(H, block_side.u + np.array([3.0, -2.0]), (1.0, -0.5) if k >= 120 else (0.0, 0.0))
    assert peak == 60.0 or np.abs(block_side.d_load).max() > 0  # the limit or the load filter was exercised
    assert np.abs(block_side.filter.disturbance[2:3]).max() > 0


def test_the_maps_and_forces_are_their_numpy_statements(controller, model):
    """ee_and_map (lr_kf_map) and applied (lr_kf_applied) are FormerFilter's numpy, bit for bit, at many poses."""
    f = controller.filter
    observer = controller.observer
    former = FormerFilter(f, controller_parameters(controller="nlc-kf"),
                          lambda q: observer.coordinate_map(model.constraint(q)[1]))
    rng = np.random.default_rng(5)
    saved = f.get_state()
    for _ in range(100):
        x = equilibrium_state(model, -0.7 + 0.05 * rng.normal(), -0.4 + 0.05 * rng.normal())
        q = model.expand(x + rng.normal(scale=1e-3, size=x.size))[0]
        assert np.array_equal(f.ee_and_map(q), former.ee_and_map(q))
        f.map = former.map = former.ee_and_map(q)
        f.z[f.nx:] = former.z[f.nx:] = rng.normal(scale=5.0, size=f.nz - f.nx)
        u = rng.normal(scale=50.0, size=2)
        assert f.applied(u) == former.applied(u)
    f.set_state(saved)


def test_the_applied_forces_of_two_modes_are_their_numpy_statement():
    """lr_kf_applied with n = 2 (the kernel's limit) on a random map: FormerFilter's numpy to round-off."""
    rng = np.random.default_rng(7)
    n = 2
    for _ in range(20):
        JTt, w, u = rng.normal(size=(2 + n, 2)), rng.normal(size=2 + n + 4), rng.normal(size=2)
        A = JTt[2:]
        f = A.T @ np.linalg.solve(A @ A.T, w[2:2 + n]) + w[2 + n:4 + n]
        F = u + w[:2] - JTt[:2] @ (f - w[2 + n:4 + n])
        got_F, got_f, m = np.zeros(2), np.zeros(2), np.ascontiguousarray(JTt)
        assert load().lr_kf_applied(n, address(m), address(w), address(u), address(got_F), address(got_f)) == 0
        np.testing.assert_allclose(got_f, f, rtol=1e-11, atol=1e-12)
        np.testing.assert_allclose(got_F, F, rtol=1e-11, atol=1e-12)
    assert load().lr_kf_applied(3, address(m), address(w), address(u), address(got_F), address(got_f)) != 0


def test_at_rest_the_filter_blends_into_its_slower_modal_load(params, model):
    """On the sensors the filter has a second gain, designed for the slower modal load of
    kf_rest_load_drift, and its correction takes K + rest (K_rest - K): a share of 0 is the first gain's
    step bit for bit, a share of 1 the step of a filter designed for the slower load; with the exact state
    there is no second gain."""
    from flexlambda.robot.control.nlc_kf import DisturbanceFilter

    pose = DESIGN["pose"]
    blended = DisturbanceFilter(model, H, params, pose, rest_load_drift=float(params["kf_rest_load_drift"]))
    fast = DisturbanceFilter(model, H, params, pose)
    slow = DisturbanceFilter(model, H, {**params, "kf_load_drift": params["kf_rest_load_drift"]}, pose)
    assert np.array_equal(slow.K, blended.K_rest) and not np.allclose(blended.K, blended.K_rest)
    assert build_controller(params, model=model).filter.K_rest is not None
    assert build_controller({**params, "measurement": "ideal"}, model=model).filter.K_rest is None
    x0 = equilibrium_state(model, params["x_ee_start"], params["y_ee_start"])
    plant, sensors, hold = Plant(model, x0, 5e-4), SensorModel(params), np.zeros(2)
    twin = DisturbanceFilter(model, H, params, pose, rest_load_drift=float(params["kf_rest_load_drift"]))
    for k in range(200):
        y = sensors.read(k * H, plant.q, plant.qd)
        blended.estimate(y, hold, rest=0.0)
        fast.estimate(y, hold)
        twin.estimate(y, hold, rest=1.0)
        slow.estimate(y, hold)
        assert np.array_equal(blended.z, fast.z)
        np.testing.assert_allclose(twin.z, slow.z, rtol=1e-9, atol=1e-12)
        hold = -3e4 * (plant.q[:2] - x0[:2]) - 600 * plant.qd[:2]
        plant.advance(H, hold, (1.0, -1.0) if k >= 100 else (0.0, 0.0))
    assert not np.allclose(twin.z, fast.z)  # the two gains differ once the load comes


def test_with_a_delay_the_filter_predicts_through_the_forces_applied_since(params, model):
    """A reading delayed by d samples: the filter corrects its estimate at the reading's instant and predicts
    it to the present with the d forces applied since. Without corrections (K = 0) both filters are the
    same open-loop prediction from the robot at rest, the delayed one d steps (of zero force) longer."""
    from flexlambda.robot.control.nlc_kf import DisturbanceFilter

    pose = DESIGN["pose"]
    plain = DisturbanceFilter(model, H, params, pose)
    late = DisturbanceFilter(model, H, {**params, "measurement_delay": 2 * H}, pose)
    assert (plain.delay_samples, late.delay_samples) == (0, 2)
    for f in (plain, late):
        f._arrays[0][:] = 0.0  # the gain the kernel reads: no correction
    x0 = equilibrium_state(model, *pose)
    q0, qd0 = model.expand(x0)
    y = np.r_[x0[:2], qd0[:2], plain.gauges @ q0[4:]]  # the robot at rest, read exactly
    rng = np.random.default_rng(8)
    u = rng.normal(size=(40, 2)) * 5.0
    for k in range(40):
        out_plain = plain.estimate(y, u[k - 1] if k else np.zeros(2))
        out_late = late.estimate(y, u[k - 1] if k else np.zeros(2))
        for a, b in zip(out_plain, out_late):
            assert np.allclose(a, b, rtol=1e-9, atol=1e-12)
    assert np.allclose(plain.z, late.z, rtol=1e-9, atol=1e-12)
    assert abs(plain.z[0] - x0[0]) > 1e-6  # the forces moved it: the check is not at rest
    with pytest.raises(UserError, match="whole number of samples"):
        DisturbanceFilter(model, H, {**params, "measurement_delay": 1.5 * H}, pose)
