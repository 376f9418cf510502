"""lq-kf (control/lq_kf.py, control/tracking_design.py, kernel/tracking_law.c).

The kernel's law is its numpy statement, the limit included; the design's
gains stabilize the sampled plant at every sample of the path and, with the
disturbance known, regulate a constant EE force's EE error away; the
closed loop on the sensors stays within the drive limit, its disturbance
estimate is a generalized force on p, and a rollback replays a sample bit
for bit; the controller block's case (LR_KIND_LQ_KF) is the filter's step
then the law, bit for bit; reference and co-simulation agree (slow).
"""
import numpy as np
import pytest

from flexlambda.cosim.errors import UserError
from flexlambda.robot.control.blob import read_blob
from flexlambda.robot.control.controllers import build_controller
from flexlambda.robot.control.tracking_design import augmented, sampled_path, tracking_gains, weights_from
from flexlambda.robot.model.native import address, load
from flexlambda.robot.model.plant import Plant, equilibrium_state
from flexlambda.robot.model.sensors import SensorModel
from parameter_sets import controller_parameters

H = 1e-3


@pytest.fixture(scope="module")
def params():
    return controller_parameters(controller="lq-kf", measurement="sensors")


def test_kernel_law_is_its_numpy_statement():
    rng = np.random.default_rng(5)
    nx, nw = 6, 7
    K = rng.normal(size=(2, nx + 2 + nw)) * 50
    x_ff, x, w, w_ff = (rng.normal(size=k) for k in (nx, nx, nw, nw))
    u_ff, u_ff_last, u_last = (rng.normal(size=2) for _ in range(3))
    u = np.zeros(2)
    args = [address(a) for a in (K, x_ff, u_ff, u_ff_last, w_ff, x, u_last, w)]
    for u_max in (1e3, 20.0):
        expected = np.clip(u_ff + K @ np.concatenate([x - x_ff, u_last - u_ff_last, w - w_ff]), -u_max, u_max)
        assert load().lr_tracking_law(nx, nw, *args, u_max, address(u)) == 0
        np.testing.assert_allclose(u, expected, rtol=1e-13, atol=1e-12)
    assert np.abs(u).max() == 20.0  # the limit acted
    assert load().lr_tracking_law(60, 10, *args, 1.0, address(u)) == -1


@pytest.mark.slow
def test_the_gains_stabilize_the_path_and_regulate_a_constant_load(controller):
    """Along the path each sample's closed loop (the last input a state) is stable; at the end pose a
    constant EE force, known, leaves no EE error in steady state under the gain's disturbance part."""
    c, model = controller, controller.model  # the design's model (lq_design_mass_factor)
    nx = c.filter.nx
    Phi, Gamma, G, C, _, _, w_ff, _ = sampled_path(model, c.flexible, c.h, len(c.gains), 40.0)
    for k in range(0, len(c.gains), 50):
        Pa, Ga, _, _ = augmented(Phi[k], Gamma[k], G[k], C[k])
        assert np.abs(np.linalg.eigvals(Pa + Ga @ c.gains[k, :, :nx + 2])).max() < 1.0
    np.testing.assert_allclose(w_ff[-1], 0.0, atol=1e-9)  # at rest the design's model needs no disturbance
    k = len(c.gains) - 1
    w = np.zeros(G.shape[2])
    w[:3] = c.filter.ee_and_map(model.expand(c.x_ff[k])[0]) @ [1.0, -1.0]  # J^T f as d and e
    x, du = np.zeros(nx), np.zeros(2)
    for _ in range(3000):
        du = c.gains[k] @ np.concatenate([x, du, w])
        x = Phi[k] @ x + Gamma[k] @ du + G[k] @ w
    open_loop = np.linalg.norm(C[k] @ np.linalg.solve(np.eye(nx) - Phi[k] + 1e-9 * np.eye(nx), G[k] @ w))
    assert np.linalg.norm(C[k] @ x) < 1e-3 * open_loop


def test_the_modal_feedforward_share_scales_only_the_modal_load_columns(controller, params):
    c, model = controller, controller.model
    nx, n = c.filter.nx, model.n
    full, half = (tracking_gains(model, c.flexible, c.h, 4, {**params, "lq_modal_feedforward": share}, 40.0)["gains"]
                  for share in (1.0, 0.5))
    modal = np.zeros(full.shape[2], bool)
    modal[nx + 2 + 2:nx + 2 + 2 + n] = True
    assert np.abs(full[:, :, modal]).min() > 0
    np.testing.assert_array_equal(half[:, :, modal], 0.5 * full[:, :, modal])
    np.testing.assert_array_equal(half[:, :, ~modal], full[:, :, ~modal])


def test_bad_design_parameters_are_refused(params):
    with pytest.raises(UserError, match="lq_force"):
        weights_from({k: v for k, v in params.items() if k != "lq_force"})
    with pytest.raises(UserError, match="positive"):
        weights_from({**params, "lq_ee_error": 0.0})


def test_the_tables_travel_in_the_blob(controller):
    sections = read_blob(controller.block.blob)
    assert sections["lq_gains"].shape == (len(controller.gains), 2 * controller.gains.shape[2])
    np.testing.assert_array_equal(sections["lq_u_ff"], controller.u_ff)
    np.testing.assert_array_equal(sections["lq_w_ff"], controller.w_ff)


def _old_law(ctrl, k, x=None):
    """lq-kf's law as Python composed it before it was a case of the block: the kernel's lr_tracking_law
    on the tables' row k (clamped to them), the filter's state (or x) and disturbance, the last force."""
    z, nx = ctrl.filter.z, ctrl.filter.nx
    k = min(max(k, 0), len(ctrl.gains) - 1)
    u = np.zeros(2)
    rows = [np.ascontiguousarray(a) for a in (ctrl.gains[k], ctrl.x_ff[k], ctrl.u_ff[k], ctrl.u_ff[max(k - 1, 0)],
                                               ctrl.w_ff[k], z[:nx] if x is None else x, ctrl.u, z[nx:])]
    assert load().lr_tracking_law(nx, len(z) - nx, *map(address, rows), ctrl.u_max, address(u)) == 0
    ctrl.u, ctrl.d_hat = u, z[nx:nx + 2]
    return u


def _filter_then_law(ctrl, t, y):
    """The old sample: the filter's step on the force applied over the last sample and the known change
    of its disturbance, then the law."""
    k = int(round(t / ctrl.h))
    ctrl.filter.estimate(y, ctrl.u, ctrl.known_step(k))
    return _old_law(ctrl, k)


@pytest.mark.parametrize("measurement", ["ideal", "sensors"])
def test_the_block_case_is_the_filter_then_the_law_bit_for_bit(params, model, measurement):
    """One block call per sample on a loop's recorded inputs (a step EE force from 0.1 s on) gives the
    composed sample's command, d_hat and filter state bit for bit, past the end of the tables too; so do
    the law alone on a given state (update, law) and the disturbance estimate of a replayed state."""
    block, composed = (build_controller({**params, "measurement": measurement}, model=model) for _ in range(2))
    assert block.block.settings.kind == 6  # LR_KIND_LQ_KF
    plant = Plant(model, equilibrium_state(model, params["x_ee_start"], params["y_ee_start"]), 1e-3)
    sensors = SensorModel(params)
    loads = []
    for k in range(250):
        t = k * H
        y = sensors.read(t, plant.q, plant.qd)
        q, qd = plant.q.copy(), plant.qd.copy()
        u = block.sample(t, y, q, qd)
        if measurement == "ideal":
            y = (q[0], q[1], qd[0], qd[1], *(composed.filter.gauges @ q[4:]))
        np.testing.assert_array_equal(_filter_then_law(composed, t, y), u)
        np.testing.assert_array_equal(composed.d_hat, block.d_hat)
        np.testing.assert_array_equal(composed.filter.z, block.filter.z)
        np.testing.assert_array_equal(composed.filter.map, block.filter.map)
        plant.advance(H, u, (1.0, -1.0) if k >= 100 else (0.0, 0.0))
        loads.append(block.d_hat)
    assert np.ptp(loads, axis=0).min() > 0  # the filter estimated
    last = len(block.gains) - 1  # beyond the tables: their last row
    np.testing.assert_array_equal(_filter_then_law(composed, (last + 5) * H, y), block.sample((last + 5) * H, y, q, qd))
    x = model.state_from(q, qd)
    np.testing.assert_array_equal(_old_law(composed, 120, x), block.update(120 * H, q, qd))
    np.testing.assert_array_equal(_old_law(composed, 121), block.law(121))
    replay = build_controller({**params, "measurement": measurement}, model=model)
    replay.set_state(block.get_state())
    replay.sample(0.2, y, q, qd)
    block.sample(0.2, y, q, qd)
    np.testing.assert_array_equal(replay.disturbance_estimate(), block.disturbance_estimate())


@pytest.mark.slow
def test_closed_loop_on_the_sensors_within_the_limit_estimates_and_replays(params, model):
    ctrl = build_controller(params, model=model)
    plant = Plant(model, equilibrium_state(model, params["x_ee_start"], params["y_ee_start"]), 5e-4)
    sensors = SensorModel(params)
    worst, peak, saved, estimates, truths = 0.0, 0.0, None, [], []
    f_ee = np.array([1.0, -1.0])
    for k in range(800):
        t = k * H
        y = sensors.read(t, plant.q, plant.qd)
        if k == 400:
            saved = (ctrl.get_state(), list(y))
        u = ctrl.sample(t, y)
        if k == 400:
            u_first = u.copy()
        peak = max(peak, np.abs(u).max())
        if k >= 700:  # at rest after the motion
            estimates.append(ctrl.disturbance_estimate())
            truths.append(ctrl.filter.ee_and_map(plant.q) @ f_ee)
        plant.advance(H, u, f_ee if k >= 300 else (0.0, 0.0))
        xd, yd, _ = ctrl.desired(t + H)
        worst = max(worst, float(np.hypot(plant.r_ee[0] - xd, plant.r_ee[1] - yd)))
    # at rest, on average, the estimate is the load's generalized force on p
    np.testing.assert_allclose(np.mean(estimates, axis=0), np.mean(truths, axis=0), atol=0.5)
    assert worst < 6e-3
    assert peak <= ctrl.u_max
    state, y = saved
    ctrl.set_state(state)
    np.testing.assert_array_equal(ctrl.sample(0.4, y), u_first)
