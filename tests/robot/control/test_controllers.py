"""The controllers: exactness along q_d, the observers, the gain design.

- With the exact model and no disturbance, ``nlc`` and ``nlc-dob`` give u_ff
  along q_d, and their sampled output is the hold-aware feedforward.
- ``nlc-mdob`` estimates a constant cart force and a constant EE force, in a
  closed loop driven here on the plant: the cart force within 1 % in 50 ms,
  the EE force within 5 % in 100 ms.
- ``nlc-dob``'s observer is eq. (15), checked against numpy.
- The LQR design: a stable closed loop, continuous and sampled, and the
  linearized law *is* the LQR feedback; ssp/gains.ssv is what the design
  computes today.
"""
import subprocess
import sys

import numpy as np
import pytest
from scipy.linalg import expm

from flexlambda.robot.control.controllers import build_controller
from flexlambda.robot.control.gains import DESIGN, closed_loop_eigenvalues, design_nlc_gains, shipped_gains
from flexlambda.robot.control.observers import PaperObserver
from flexlambda.robot.model.plant import Plant, equilibrium_state
from flexlambda.robot.model.robot import RobotModel
from flexlambda.robot.parameters import load_parameter_set, read_ssv

H = 1e-3  # the controller's sample time under test


@pytest.fixture(scope="module")
def robot():
    return load_parameter_set("robot")


@pytest.fixture(scope="module")
def gains():
    return load_parameter_set("gains")


@pytest.fixture(scope="module")
def model(robot):
    return RobotModel(robot)


@pytest.fixture(scope="module")
def controller_params(robot, gains):
    """What the controller component gets: its model, its gains, its own set (ssp/controller.ssv).

    Without the drive limit: these tests state the laws, at states that ask for more than it
    (test_drive_limit.py tests the limit)."""
    own = load_parameter_set("controller")
    return {**robot, **gains, **own, "sample_time": H, "u_max": 1e12}


@pytest.fixture(scope="module")
def make(controller_params, model):
    def make(kind, **overrides):
        return build_controller({**controller_params, **overrides, "controller": kind}, model=model)
    return make


def matrix(values, name, rows, cols):
    return np.array([[values[f"{name}_{r}_{c}"] for c in range(1, cols + 1)] for r in range(1, rows + 1)])


# -- 1. exactness along q_d -------------------------------------------------------

@pytest.mark.parametrize("kind", ["nlc", "nlc-dob"])
def test_law_reproduces_the_feedforward_along_q_d(make, kind):
    c = make(kind)
    tab = c.table
    worst = 0.0
    for i in range(0, len(tab.t), 37):
        u = c.law(tab.q[i], tab.qd[i], tab.q[i], tab.qd[i], tab.qdd[i])
        worst = max(worst, np.abs(u - tab.u[i]).max())
    assert worst < 1e-9, f"{kind}: law(q_d) differs from u_ff by {worst:.3g} N"


def test_q_d_is_a_motion_of_the_model_under_u_ff(make, model):
    """All rows of eq. (4) hold along the table, so the left inverse in the law drops nothing."""
    tab = make("nlc").table
    worst = 0.0
    for i in range(0, len(tab.t), 37):
        M, f, Bu = model.reduced(tab.q[i], tab.qd[i])
        worst = max(worst, np.abs(M @ tab.qdd[i] - f - Bu @ tab.u[i]).max())
    assert worst < 1e-6, f"eq. (4) residual along q_d: {worst:.3g}"


@pytest.mark.parametrize("kind", ["nlc", "nlc-dob"])
def test_sampled_output_along_q_d_is_the_hold_aware_feedforward(make, kind):
    c = make(kind)
    tab = c.table
    means = tab.hold_means(H)
    per = int(round(H / tab.dt))
    # the mean of u_ff over [t_k, t_k + h), integrated here by the trapezoid rule
    trapezoid = np.array([np.trapezoid(tab.u[k * per:(k + 1) * per + 1], dx=tab.dt, axis=0) / H
                          for k in range(len(means))])
    assert np.abs(trapezoid - means).max() < 1e-3
    worst = 0.0
    for k in range(len(means)):
        i = k * per
        u = c.update(k * H, tab.q[i], tab.qd[i])
        worst = max(worst, np.abs(u - means[k]).max())
    assert worst < 1e-9, f"{kind}: sampled output differs from the hold means by {worst:.3g} N"
    # no velocity error along q_d: the paper's observer stays at zero (to round-off)
    assert np.abs(c.d_hat).max() < 1e-9


# -- 2. the momentum observer of nlc-mdob -------------------------------------------

def closed_loop_estimates(controller, model, robot, cart_force, ee_force, duration):
    """Drive the controller on the plant from rest at the start pose; its estimates per sample."""
    plant = Plant(model, equilibrium_state(model, robot["x_ee_start"], robot["y_ee_start"]))
    times, carts, ee = [], [], []
    for k in range(int(round(duration / H)) + 1):
        u = controller.update(k * H, plant.q, plant.qd)
        times.append(k * H)
        carts.append(controller.observer.d_hat[:2].copy())
        ee.append(controller.estimated_ee_force(plant.q))
        plant.advance(H, u + np.asarray(cart_force, float), ee_force)
    return np.array(times), np.array(carts), np.array(ee)


def settling_time(times, estimate, truth, tolerance):
    """First time from which the relative error stays within ``tolerance`` for the rest of the window."""
    error = np.linalg.norm(estimate - truth, axis=1) / np.linalg.norm(truth)
    outside = np.flatnonzero(error > tolerance)
    if outside.size == 0:
        return times[0]
    if outside[-1] == len(times) - 1:
        return np.inf
    return times[outside[-1] + 1]


# The motion starts at t_m = 0.2 s; 0.15 s covers the convergence with the robot (nearly) at rest.
WINDOW = 0.15


def test_momentum_observer_estimates_a_constant_cart_force(make, model, robot):
    c = make("nlc-mdob")
    assert c.traj.parameters.t_m > WINDOW
    truth = np.array([5.0, -3.0])
    times, carts, _ = closed_loop_estimates(c, model, robot, truth, (0.0, 0.0), WINDOW)
    t_conv = settling_time(times, carts, truth, 0.01)
    print(f"cart force [5, -3] N estimated within 1 % after {t_conv * 1e3:.0f} ms")
    assert t_conv <= 0.050, f"cart force within 1 % only after {t_conv * 1e3:.0f} ms (wanted <= 50 ms)"
    assert np.allclose(c.d_hat, carts[-1])  # what the controller reports is the observer's estimate


def test_momentum_observer_estimates_a_constant_ee_force(make, model, robot):
    c = make("nlc-mdob")
    truth = np.array([1.0, -1.0])
    times, _, ee = closed_loop_estimates(c, model, robot, (0.0, 0.0), truth, WINDOW)
    t_conv = settling_time(times, ee, truth, 0.05)
    print(f"EE force [1, -1] N estimated within 5 % after {t_conv * 1e3:.0f} ms")
    assert t_conv <= 0.100, f"EE force within 5 % only after {t_conv * 1e3:.0f} ms (wanted <= 100 ms)"


# -- 3. the paper's observer, eq. (15) ------------------------------------------------

def test_paper_observer_step_is_eq_15():
    rng = np.random.default_rng(1)
    Hm = np.array([[2e-4, 3e-5], [1e-5, 1.5e-4]])
    P = np.array([[1.0, 0.2], [0.2, 0.8]])
    obs = PaperObserver(Hm, P, H)
    d0 = np.array([0.7, -1.1])
    obs.set_state({"d_hat": d0})
    M = rng.normal(size=(5, 5))
    M = M @ M.T + 5 * np.eye(5)
    ed = np.array([0.03, -0.02])
    expected = d0 + H * np.linalg.inv(Hm) @ np.linalg.inv(M[:2, :2]).T @ P @ ed
    assert np.allclose(obs.update(M, ed), expected, rtol=1e-12, atol=0)


def test_nlc_dob_applies_eq_13_and_advances_eq_15(make, model, gains):
    """One sample off the path: u = law - d_hat (eq. 13), then d_hat += h H^-1 M_a(q)^-T P e_a'."""
    c = make("nlc-dob")
    tab = c.table
    t = 0.45
    i = tab.index(t)
    x = model.state_from(tab.q[i], tab.qd[i])
    x += np.r_[2e-3, -1e-3, 4e-4, 0.05, -0.08, 0.3][: len(x)]  # off the path, in position and speed
    q, qd = model.expand(x)
    d0 = np.array([2.0, -1.5])
    c.observer.set_state({"d_hat": d0})

    u = c.update(t, q, qd)

    k = c.sample_index(t)
    hold = tab.hold_means(H)[k] - tab.u[k * int(round(H / tab.dt))]
    assert np.allclose(u, c.law(q, qd, tab.q[i], tab.qd[i], tab.qdd[i]) + hold - d0, rtol=0, atol=1e-9)
    M = model.reduced(q, qd)[0]
    Hm, P = matrix(gains, "H", 2, 2), matrix(gains, "P", 2, 2)
    ed_a = (qd - tab.qd[i])[:2]
    expected = d0 + H * np.linalg.inv(Hm) @ np.linalg.inv(M[:2, :2]).T @ P @ ed_a
    assert np.allclose(c.observer.d_hat, expected, rtol=1e-10, atol=0)


# -- 4. the gains ---------------------------------------------------------------------

@pytest.fixture(scope="module")
def design(model):
    d = DESIGN
    return design_nlc_gains(model, d["pose"], ee_error=d["ee_error"], ee_speed=d["ee_speed"],
                            elastic=d["elastic"], force=d["force"])


def test_lqr_closed_loop_is_stable_continuous_and_sampled(design):
    _, _, K, (A, B) = design
    poles = closed_loop_eigenvalues(A, B, K)
    assert poles.real.max() < 0, f"closed-loop poles {poles}"
    # the same feedback held over 1 ms samples (zero-order hold discretization)
    N = A.shape[0]
    E = expm(np.block([[A, B], [np.zeros((2, N + 2))]]) * H)
    radius = np.abs(np.linalg.eigvals(E[:N, :N] - E[:N, N:] @ K)).max()
    assert radius < 1.0, f"sampled closed loop: spectral radius {radius}"


def test_linearized_law_is_the_lqr_feedback(make, model, design):
    """Finite differences of eq. (5) with the shipped K_P, K_D around the design pose give -K_lqr."""
    _, _, K_lqr, (A, B) = design
    c = make("nlc")
    x0 = equilibrium_state(model, *DESIGN["pose"])
    q0, qd0 = model.expand(x0)
    zero = np.zeros(model.nq)
    law = lambda x: c.law(*model.expand(x), q0, qd0, zero)  # noqa: E731
    assert np.abs(law(x0)).max() < 1e-9  # at rest on the target: no force
    N, eps = len(x0), 1e-7
    K_law = np.zeros((2, N))
    for j in range(N):
        dx = np.zeros(N)
        dx[j] = eps
        K_law[:, j] = -(law(x0 + dx) - law(x0 - dx)) / (2 * eps)
    scale = np.abs(K_lqr).max(axis=0)
    assert np.all(np.abs(K_law - K_lqr).max(axis=0) <= 1e-6 * scale), (K_law, K_lqr)
    # and the plant under the law itself, linearized, has the LQR's poles
    closed = lambda x: model.state_derivative(x, law(x))  # noqa: E731
    A_cl = np.column_stack([(closed(x0 + e) - closed(x0 - e)) / (2 * eps) for e in np.eye(N) * eps])
    want = np.sort_complex(closed_loop_eigenvalues(A, B, K_lqr))
    got = np.sort_complex(np.linalg.eigvals(A_cl))
    assert np.allclose(got, want, rtol=1e-5), (got, want)


def test_gains_file_is_what_the_design_computes(model, gains, tmp_path):
    computed = shipped_gains(model)
    assert set(computed) == set(gains)
    for name, value in computed.items():
        assert gains[name] == pytest.approx(value, rel=1e-9, abs=1e-9 * max(1.0, abs(value))), name
    # and the file's command writes the same values
    target = tmp_path / "gains.ssv"
    subprocess.run([sys.executable, "-m", "flexlambda.robot.control.gains", str(target)], check=True,
                   capture_output=True)
    written = read_ssv(target)
    assert written == pytest.approx({name: float(v) for name, v in gains.items()}, rel=1e-9)
