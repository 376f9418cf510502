"""The true disturbance on p = [s1, s2, qe] and the observers' estimates of it (study/estimates.py).

- T = dq/dp keeps the loop closed (C T = 0) and Q_p = T^T Q does the virtual
  work of the applied forces along any motion of p;
- nlc-dob reports eq. (15)'s drive estimate with nothing on qe, nlc-mdob its
  momentum observer's estimate;
- in a run under the EE force the momentum observer's estimate follows the
  true disturbance the reference applies; disturbance.csv has what was recorded.
"""
import numpy as np
import pytest

from flexlambda.robot.control.controllers import build_controller
from flexlambda.robot.control.observers import coordinate_map
from flexlambda.robot.model.plant import equilibrium_state
from flexlambda.robot.model.robot import RobotModel
from flexlambda.robot.study.estimates import estimate_of, true_disturbance, write_disturbance
from flexlambda.robot.study.reference import run_reference
from flexlambda.robot.study.system import component_parameters


@pytest.fixture(scope="module")
def model():
    return RobotModel(component_parameters("undisturbed")["plant"], n_modes=2)


def test_the_coordinate_map_keeps_the_loop_closed(model):
    q = model.expand(equilibrium_state(model, -0.55, -0.52))[0]
    q[4:] = [2e-3, -5e-4]
    C = model.constraint(q)[1]
    T = coordinate_map(C)
    assert T.shape == (model.nq, 2 + model.n)
    assert np.abs(C @ T).max() < 1e-12
    assert np.array_equal(T[np.r_[0, 1, 4:model.nq]], np.eye(2 + model.n))


def test_the_true_disturbance_does_the_work_of_the_applied_forces(model):
    x = equilibrium_state(model, -0.55, -0.52)
    q = model.expand(x)[0]
    F, f = np.array([3.0, -2.0]), np.array([1.5, 4.0])
    Q_p = true_disturbance(model, q, F, f)
    assert np.allclose(true_disturbance(model, q, F, np.zeros(2)), [*F, 0.0, 0.0], atol=1e-12)
    # along a small motion dp (closed loop by expand), F on the carts and f at the EE do Q_p . dp
    dp = np.array([1e-7, -2e-7, 3e-8, -1e-8])
    x2 = x.copy()
    x2[:len(dp)] += dp
    q2 = model.expand(x2)[0]
    work = F @ (q2[:2] - q[:2]) + f @ (model.ee(q2)[0] - model.ee(q)[0])
    assert Q_p @ dp == pytest.approx(work, rel=1e-5)


def _states(model, rows: int, seed: int) -> np.ndarray:
    """[q, qd] of ``rows`` closed-loop states near the equilibrium, with some bending and speed."""
    rng = np.random.default_rng(seed)
    x0 = equilibrium_state(model, -0.55, -0.52)
    m = 2 + model.n
    out = []
    for _ in range(rows):
        x = x0.copy()
        x[:2] += rng.normal(size=2) * 0.01
        x[2:m] += rng.normal(size=model.n) * 1e-3
        x[m:] = rng.normal(size=m) * 0.1
        out.append(np.concatenate(model.expand(x)))
    return np.array(out)


def test_the_kernels_true_disturbance_is_its_numpy_statement(model):
    X = _states(model, 12, seed=4)
    q = X[:, :model.nq]
    rng = np.random.default_rng(5)
    F, f = rng.normal(size=(12, 2)) * 10, rng.normal(size=(12, 2))
    expected = [coordinate_map(model.constraint(q[k])[1]).T @ model.applied_forces(q[k], F[k], f[k])
                for k in range(12)]
    assert np.allclose(model.true_disturbance(q, F, f), expected, rtol=1e-13, atol=1e-13)
    assert np.array_equal(true_disturbance(model, q[3], F[3], f[3]), model.true_disturbance(q, F, f)[3])


def test_the_kernels_actuated_disturbance_is_eq_12_of_the_forces(model):
    X = _states(model, 12, seed=6)
    rng = np.random.default_rng(7)
    F, f = rng.normal(size=(12, 2)) * 10, rng.normal(size=(12, 2))
    expected = []
    for k in range(12):
        q, qd = X[k, :model.nq], X[k, model.nq:]
        M, _, Bu = model.reduced(q, qd)
        d = M @ (model.accel(q, qd, model.applied_forces(q, F[k], f[k])) - model.accel(q, qd))
        expected.append(np.linalg.solve(Bu.T @ Bu, Bu.T @ d))
    assert np.allclose(model.actuated_disturbance(X, F, f), expected, rtol=1e-12, atol=1e-12)
    assert np.allclose(model.actuated_disturbance(X, F, 0 * f)[:, :2], F, rtol=1e-10)  # cart forces act on the drives
    with pytest.raises(ValueError, match="12 states, 11 cart forces"):
        model.actuated_disturbance(X, F[:11], f)


def test_each_observer_reports_its_estimate_on_p():
    params = component_parameters("combined", "nlc-mdob")["controller"]
    mdob = build_controller(params)
    mdob.observer.estimate[:] = [1.0, 2.0, 3.0]
    assert np.array_equal(estimate_of(mdob), [1.0, 2.0, 3.0])
    dob = build_controller({**params, "controller": "nlc-dob"})
    dob.d_hat = [4.0, -5.0]
    assert np.array_equal(estimate_of(dob), [4.0, -5.0, 0.0])
    assert estimate_of(build_controller({**params, "controller": "nlc"})) is None
    kf = build_controller({**params, "controller": "nlc-kf"})
    w = kf.filter.disturbance
    w[:] = np.arange(1.0, len(w) + 1)  # d (2), e (1), the sine's s (2) and its quadrature
    assert np.allclose(estimate_of(kf), [1.0, 2.0, 3.0] + kf.filter.map @ [4.0, 5.0], rtol=1e-15)


def test_the_momentum_observer_follows_the_ee_force(tmp_path):
    run = run_reference(component_parameters("ee_force", "nlc-mdob"), stop=0.55, lyapunov=False, estimates=True)
    d = run.disturbance
    t = d["time"]
    window = (t > 0.45) & (t < 0.55)  # within the EE force step (g = 1), after its onset
    for p in ("s1", "s2", "qe1"):
        true, est = d[f"Q_{p}"][window], d[f"Q_hat_{p}"][window]
        assert np.abs(true).max() > 1.0  # the load does act on every coordinate
        assert np.abs(est - true).max() < 0.15 * np.abs(true).max(), p
    path = write_disturbance(tmp_path, d)
    header = path.read_text().splitlines()[0].split(",")
    assert header == list(d) and "Q_hat_qe1" in header
    assert np.allclose(np.loadtxt(path, delimiter=",", skiprows=1)[:, 1], d["Q_s1"], rtol=1e-15)
