"""The control laws the kernel evaluates against their numpy statement.

lr_nlc_law, lr_fl_law, and nlc-mdob's observer and re-solved reference.

The readable numpy versions below are the laws as written in
control/controllers.py's docstring; the controllers call the kernel, which
must give the same forces to round-off (~1e-12 relative) at random states
off the desired motion, at and between the sample instants.
"""
import numpy as np
import pytest

from flexlambda.robot.control.controllers import build_controller
from flexlambda.robot.model.robot import RobotModel
from flexlambda.robot.parameters import load_parameter_set

H = 1e-3
RTOL = 1e-12


@pytest.fixture(scope="module")
def model():
    return RobotModel(load_parameter_set("robot"))


@pytest.fixture(scope="module")
def make(model):
    # the laws as stated, without the drive limit (the random states ask for far more than 150 N)
    params = {**load_parameter_set("robot"), **load_parameter_set("gains"), **load_parameter_set("controller"),
              "sample_time": H, "u_max": 1e12}

    def make(kind):
        return build_controller({**params, "controller": kind}, model=model)
    return make


def numpy_nlc_law(model, K_P, K_D, q, qd, q_d, qd_d, qdd_d, Q=None):
    """Eq. (5): u = B_u^+ (M (q_d'' - K_P e - K_D e') - f - d), d = Q + C^T lambda(Q)."""
    M, f, Bu = model.reduced(q, qd)
    rhs = M @ (qdd_d - K_P @ (q - q_d) - K_D @ (qd - qd_d)) - f
    if Q is not None:
        C = model.constraint(q)[1]
        X = np.linalg.solve(M, np.column_stack([Q, C.T]))
        lam = np.linalg.solve(C @ X[:, 1:], -C @ X[:, 0])
        rhs = rhs - (Q + C.T @ lam)
    return np.linalg.solve(Bu.T @ Bu, Bu.T @ rhs)


def numpy_fl_law(model, kp, kd, q, qd, q_d, qd_d, qdd_d):
    """Drive forces giving the rigid mechanism s'' = s_d'' - kp (s - s_d) - kd (s' - s_d')."""
    s_acc = qdd_d[:2] - kp * (q[:2] - q_d[:2]) - kd * (qd[:2] - qd_d[:2])
    qr, qdr = np.array(q, float), np.array(qd, float)
    qr[4:] = 0.0
    qdr[4:] = 0.0
    M, fp = model.mass_force(qr, qdr)
    _, C, gamma = model.constraint(qr, qdr)
    K = np.zeros((6, 6))  # unknowns [alpha'' (2), u (2), lambda (2)]
    rhs = np.zeros(6)
    K[:4, :2] = M[:4, 2:4]
    K[0, 2] = K[1, 3] = -1.0
    K[:4, 4:] = -C[:, :4].T
    rhs[:4] = fp[:4] - M[:4, :2] @ s_acc
    K[4:, :2] = C[:, 2:4]
    rhs[4:] = gamma - C[:, :2] @ s_acc
    return np.linalg.solve(K, rhs)[2:4]


def random_states(model, table, count, seed):
    """(t, q, qd) at sample instants during the motion, the state off the table's by a random amount."""
    rng = np.random.default_rng(seed)
    per = int(round(H / table.dt))
    for k in rng.integers(0, (len(table.t) - 1) // per, size=count):
        i = k * per
        x = model.state_from(table.q[i], table.qd[i])
        m = len(x) // 2
        x += np.r_[rng.normal(scale=2e-3, size=2), rng.normal(scale=5e-4, size=m - 2),
                   rng.normal(scale=0.05, size=2), rng.normal(scale=0.3, size=m - 2)]
        yield k * H, *model.expand(x)


def assert_close(got, want, what):
    scale = np.abs(want).max()
    assert np.abs(got - want).max() <= RTOL * scale, f"{what}: {got} vs {want}"


@pytest.mark.parametrize("kind", ["nlc", "nlc-dob", "nlc-mdob"])
def test_kernel_law_is_eq_5(make, model, kind):
    c = make(kind)
    tab = c.table
    rng = np.random.default_rng(3)
    for t, q, qd in random_states(model, tab, 40, seed=7):
        q_d, qd_d, qdd_d, _ = tab.sample(t)
        assert_close(c.law(q, qd, q_d, qd_d, qdd_d), numpy_nlc_law(model, c.K_P, c.K_D, q, qd, q_d, qd_d, qdd_d),
                     f"{kind} at t = {t}")
        # with a known applied force, as nlc-mdob's estimate enters it
        Q = rng.normal(scale=5.0, size=model.nq)
        assert_close(c.law(q, qd, q_d, qd_d, qdd_d, Q),
                     numpy_nlc_law(model, c.K_P, c.K_D, q, qd, q_d, qd_d, qdd_d, Q), f"{kind} with Q at t = {t}")


@pytest.mark.parametrize("kind", ["nlc", "nlc-dob"])
def test_sampled_update_is_the_law_plus_the_hold_correction(make, model, kind):
    """update() reads q_d from its per-sample rows; between samples it interpolates the table."""
    c = make(kind)
    tab = c.table
    for t, q, qd in random_states(model, tab, 20, seed=11):
        for when in (t, t + 0.37 * H):  # a sample instant, and one off the samples
            d0 = np.array(c.observer.d_hat) if kind == "nlc-dob" else None  # the estimate u subtracts
            u = c.update(when, q, qd)
            k = c.sample_index(when)
            q_d, qd_d, qdd_d, _ = tab.sample(when)
            want = numpy_nlc_law(model, c.K_P, c.K_D, q, qd, q_d, qd_d, qdd_d) + c.hold_correction(k)
            if kind == "nlc-dob":
                want = want - d0
            assert_close(u, want, f"{kind} at t = {when}")


def test_nlc_dob_observer_step_matches_numpy(make, model):
    """The float 2 x 2 algebra of eq. (15) inside update() against numpy's."""
    c = make("nlc-dob")
    tab = c.table
    G, P = c.observer.gain_matrix, c.observer.P
    for t, q, qd in random_states(model, tab, 20, seed=5):
        d0 = np.array(c.observer.d_hat)
        c.update(t, q, qd)
        Ma = model.reduced(q, qd)[0][:2, :2]
        ed_a = (qd - tab.sample(t)[1])[:2]
        assert_close(c.observer.d_hat, d0 + H * G @ np.linalg.solve(Ma.T, P @ ed_a), f"d_hat at t = {t}")


def test_fl_kernel_law_is_the_rigid_computed_torque(make, model):
    c = make("fl")
    tab = c.table  # the rigid feedforward
    for t, q, qd in random_states(model, tab, 40, seed=9):
        q_d, qd_d, qdd_d, _ = tab.sample(t)
        want = numpy_fl_law(model, c.kp, c.kd, q, qd, q_d, qd_d, qdd_d)
        assert_close(c.law(q, qd, q_d, qd_d, qdd_d), want, f"fl law at t = {t}")
        assert_close(c.update(t, q, qd), want + c.hold_correction(c.sample_index(t)), f"fl update at t = {t}")


def test_desired_is_the_table_on_its_grid_and_the_path_between(make):
    c = make("nlc")
    tab, traj = c.flexible, c.traj
    for i in (0, 1, 2345, len(tab.t) - 1):
        assert c.desired(tab.t[i]) == (tab.r[i, 0], tab.r[i, 1], tab.strain[i])
    assert c.desired(tab.t[-1] + 0.3) == (tab.r[-1, 0], tab.r[-1, 1], tab.strain[-1])  # the end held
    t = 0.3 + 0.43 * tab.dt
    x, y, strain = c.desired(t)
    assert (x, y) == tuple(traj.evaluate(t)[0])
    assert strain == tab.strain[tab.index(t)]


def numpy_momentum_observer_step(model, h, L, d_hat, qd0, a0, u, q, qd):
    """The momentum observer (control/observers.py), one correction in numpy.

    a1 = p'' at (q, qd) under d_hat and the held u; predicted = p0' + h/2 (a0 + a1);
    d_hat += L / h T^T M T (p' - predicted), T = dq/dp from C T = 0.
    """
    sel = np.r_[0, 1, 4:model.nq]
    a1 = numpy_momentum_acceleration(model, q, qd, d_hat, u)
    mismatch = qd[sel] - (qd0[sel] + 0.5 * h * (a0 + a1))
    C = model.constraint(q)[1]
    T = np.zeros((model.nq, len(sel)))
    T[sel, np.arange(len(sel))] = 1.0
    T[2:4] = -np.linalg.solve(C[:, 2:4], C[:, sel])
    M = model.mass_force(q, qd)[0]
    return d_hat + L * (T.T @ M @ T @ mismatch) / h


def numpy_momentum_acceleration(model, q, qd, d, u):
    """p'' with d applied on the independent coordinates and u on the carts."""
    sel = np.r_[0, 1, 4:model.nq]
    Q = np.zeros(model.nq)
    Q[sel] = d
    Q[:2] += u
    return model.accel(q, qd, Q)[sel]


def numpy_load_reference(model, c, t, d_load):
    """q_d, q_d', q_d'' re-solved so that the link, deflected by the modal load, keeps the EE on the path."""
    q_d, qd_d, qdd_d, _ = c.table.sample(t)
    if not d_load[2:].any():
        return q_d, qd_d, qdd_d
    qe = q_d[4:] + np.linalg.solve(model.link.Kee, d_load[2:])
    pos, vel, acc = c.traj.evaluate(t)[:3]
    Q = np.zeros(model.nq)
    Q[np.r_[0, 1, 4:model.nq]] = d_load
    q_r, qd_r, qdd_r, _ = model.servo(qe, qd_d[4:], pos, vel, acc, Q)
    qdd_r[4:] = qdd_d[4:]
    return q_r, qd_r, qdd_r


@pytest.mark.parametrize("off_sample", [0.0, 0.37])
def test_nlc_mdob_step_matches_numpy(make, model, off_sample):
    """nlc-mdob's kernel step (observer correction, load filter, re-solved reference, law, commit)
    sample by sample against its numpy statement, along the table with the state perturbed."""
    c = make("nlc-mdob")
    obs, tab = c.observer, c.table
    sel = np.r_[0, 1, 4:model.nq]
    per = int(round(H / tab.dt))
    rng = np.random.default_rng(13)
    for k in range(300):
        t = (k + (off_sample if k % 7 == 3 else 0.0)) * H
        i = k * per
        q = tab.q[i] + rng.normal(scale=1e-5, size=model.nq)
        qd = tab.qd[i] + rng.normal(scale=1e-3, size=model.nq)
        before = obs.get_state()
        d_load0, u0 = c.d_load.copy(), c.u.copy()
        u = c.update(t, q, qd)
        if "last_q" in before:
            d_want = numpy_momentum_observer_step(model, H, obs.L, before["d_hat"], before["last_qd"],
                                                  before["last_a"], u0, q, qd)
        else:
            d_want = before["d_hat"]
        assert_close(obs.d_hat, d_want, f"d_hat at t = {t}")
        d = obs.d_hat
        d_load = d_load0 + c._load_gain * (d - d_load0)
        assert_close(c.d_load, d_load, f"d_load at t = {t}")
        Q = np.zeros(model.nq)
        Q[sel] = d
        u_want = numpy_nlc_law(model, c.K_P, c.K_D, q, qd, *numpy_load_reference(model, c, t, d_load), Q)
        assert_close(u, u_want + c.hold_correction(c.sample_index(t)), f"u at t = {t}")
        after = obs.get_state()
        assert_close(after["last_a"], numpy_momentum_acceleration(model, q, qd, d, u), f"a0 at t = {t}")
        assert np.array_equal(after["last_qd"], qd)
    assert np.abs(obs.d_hat).max() > 0 and np.abs(c.d_load[2:]).max() > 0  # both the observer and the load moved


def test_nlc_mdob_state_round_trip(make, model):
    """get_state/set_state carry the observer and the load filter: a restored controller continues alike."""
    a, b = make("nlc-mdob"), make("nlc-mdob")
    tab = a.table
    per = int(round(H / tab.dt))
    for k in range(40):
        a.update(k * H, tab.q[k * per], tab.qd[k * per] * 1.01)
    b.set_state(a.get_state())
    for k in range(40, 60):
        q, qd = tab.q[k * per], tab.qd[k * per] * 1.01
        assert np.array_equal(a.update(k * H, q, qd), b.update(k * H, q, qd))


def test_on_the_sensors_the_update_takes_the_gains_blended_along_the_path(model):
    """update() in the sensors' gains schedule: (1 - w) [K_P; K_D] + w [K_PR; K_DR], w linear in the
    path position between rest_blend_from and rest_blend_to."""
    params = {**load_parameter_set("robot"), **load_parameter_set("sensors"), **load_parameter_set("gains"),
              **load_parameter_set("controller"), "sample_time": H, "u_max": 1e12, "measurement": "sensors",
              "controller": "nlc"}
    c = build_controller(params, model=model)
    nq = model.nq
    path = c.traj.parameters
    start, end = np.array([path.x_start, path.y_start]), np.array([path.x_end, path.y_end])
    rest_P = np.array([[params[f"KPR_{r + 1}_{k + 1}"] for k in range(nq)] for r in range(nq)])
    rest_D = np.array([[params[f"KDR_{r + 1}_{k + 1}"] for k in range(nq)] for r in range(nq)])
    weights = set()
    for t, q, qd in random_states(model, c.table, 200, seed=5):
        k = c.sample_index(t)
        along = (c.traj.evaluate(t)[0] - start) @ (end - start) / ((end - start) @ (end - start))
        w = min(max((along - params["rest_blend_from"]) / (params["rest_blend_to"] - params["rest_blend_from"]),
                    0.0), 1.0)
        weights.add(0.0 if w == 0.0 else 1.0 if w == 1.0 else 0.5)
        K_P, K_D = c.K_P + w * (rest_P - c.K_P), c.K_D + w * (rest_D - c.K_D)
        q_d, qd_d, qdd_d, _ = c.table.sample(t)
        want = numpy_nlc_law(model, K_P, K_D, q, qd, q_d, qd_d, qdd_d) + c.hold_correction(k)
        assert_close(c.update(t, q, qd), want, f"w = {w:.3f} at t = {t}")
    assert weights == {0.0, 0.5, 1.0}  # before, inside and after the blend
