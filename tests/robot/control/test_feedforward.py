"""The feedforward (docs/control.md §2): stable inversion of the non-minimum-phase EE
output, its hold-aware sampling, the rigid baseline and the cache."""
import numpy as np
import pytest

from flexlambda.robot.control import feedforward as ffmod
from flexlambda.robot.control.feedforward import (feedforward, flexible_feedforward, internal_dynamics_matrix,
                                            rigid_feedforward)
from flexlambda.robot.control.trajectory import Trajectory, TrajectoryParameters
from flexlambda.robot.model.linearize import ee_transmission_zeros
from flexlambda.robot.model.plant import Plant, equilibrium_state
from flexlambda.robot.model.robot import RobotModel
from flexlambda.robot.parameters import load_parameter_set


def paper_trajectory(model):
    """The task of the parameter sets: from the robot's start point (robot.ssv) to the controller's end."""
    return Trajectory(TrajectoryParameters.from_mapping({**model.params, **load_parameter_set("controller")}))


T_STOP = 0.9
H = 1e-3  # the controller's sample


@pytest.fixture(scope="module")
def model():
    return RobotModel(load_parameter_set("robot"))


@pytest.fixture(scope="module")
def trajectory(model):
    return paper_trajectory(model)


@pytest.fixture(scope="module")
def flexible(model, trajectory):
    return flexible_feedforward(model, trajectory, T_STOP)


@pytest.fixture(scope="module")
def rigid(model, trajectory):
    return rigid_feedforward(model, trajectory, T_STOP)


def open_loop_error(model, trajectory, held_forces) -> float:
    """Max EE distance from the path [m], nominal plant driven by held drive forces."""
    plant = Plant(model, equilibrium_state(model, *trajectory.start))
    worst = 0.0
    for k, u in enumerate(held_forces):
        plant.advance(H, u)
        worst = max(worst, float(np.linalg.norm(plant.r_ee - trajectory.evaluate((k + 1) * H)[0])))
    return worst


def test_open_loop_tracking_of_the_feedforwards(model, trajectory, flexible, rigid):
    steps = int(round(T_STOP / H))
    hold_aware = open_loop_error(model, trajectory, flexible.hold_means(H))
    sampled = open_loop_error(model, trajectory, [flexible.u[flexible.index(k * H)] for k in range(steps)])
    rigid_error = open_loop_error(model, trajectory, rigid.hold_means(H))
    print(f"\nmax EE error, open loop over {T_STOP} s: flexible hold-aware {1e3 * hold_aware:.5f} mm, "
          f"flexible u_ff(t_k) held {1e3 * sampled:.4f} mm, rigid {1e3 * rigid_error:.3f} mm")
    print(f"peak drive forces: flexible {np.abs(flexible.u).max(axis=0)} N, rigid {np.abs(rigid.u).max(axis=0)} N; "
          f"peak desired strain {np.abs(flexible.strain).max():.3e}")
    assert hold_aware <= 1e-5
    # the ordering: holding u_ff(t_k) lags by half a sample; the rigid model ignores the strip
    assert 10 * hold_aware < sampled < 5e-3
    assert 10 * sampled < rigid_error


def test_peak_forces_and_strain_are_plausible(flexible, rigid):
    peak = np.abs(flexible.u).max(axis=0)
    assert np.all(peak > 1.0) and np.all(peak < 100.0)
    assert 1e-5 < np.abs(flexible.strain).max() < 1e-3  # well inside spring steel's elastic range
    assert np.all(rigid.strain == 0.0) and np.all(rigid.q[:, 4:] == 0.0)


def test_desired_state_is_consistent(model, trajectory, flexible):
    pos, vel, _, _, _ = trajectory.evaluate(flexible.t)
    for k in range(0, len(flexible.t), 37):
        q, qd, qdd, u = flexible.q[k], flexible.qd[k], flexible.qdd[k], flexible.u[k]
        c, C, gamma = model.constraint(q, qd)
        assert np.abs(c).max() < 1e-12
        assert np.abs(C @ qd).max() < 1e-12
        assert np.abs(C @ qdd - gamma).max() < 1e-9
        r, J, _ = model.ee(q, qd)
        assert r == pytest.approx(pos[k], abs=1e-12)
        assert J @ qd == pytest.approx(vel[k], abs=1e-12)
        M, f, Bu = model.reduced(q, qd)
        residual = M @ qdd - f - Bu @ u
        assert np.abs(residual).max() < 1e-8 * max(1.0, np.abs(f).max(), np.abs(Bu @ u).max())
        assert flexible.strain[k] == pytest.approx(model.strain(q), abs=1e-15)
    # q_d' and q_d'' are the time derivatives of q_d (to the BVP's and the grid's accuracy)
    dt = flexible.dt
    assert np.abs(np.gradient(flexible.q, dt, axis=0) - flexible.qd)[1:-1].max() < 2e-6
    assert np.abs(np.gradient(flexible.qd, dt, axis=0) - flexible.qdd)[1:-1].max() < 3e-4


def test_stable_inversion_pre_and_post_actuates(model, trajectory, flexible):
    t_m, t_end = trajectory.parameters.t_m, trajectory.t_end
    qe = flexible.q[:, 4]
    assert abs(qe[0]) < 1e-8 and abs(flexible.qd[0, 4]) < 1e-6
    before = qe[flexible.index(t_m - 0.01)]
    assert abs(before) > 1e-5  # it moves before the EE does
    # backwards from t_m the elastic state decays with the right-half-plane zero
    zero_plus = ee_transmission_zeros(model, equilibrium_state(model, *trajectory.start)).real.max()
    ratio = qe[flexible.index(t_m - 0.05)] / before
    assert ratio == pytest.approx(np.exp(-zero_plus * 0.04), rel=1e-3)
    # the EE does not move before t_m: the drives hold it there against the strip
    assert np.abs(flexible.r[:flexible.index(t_m)] - trajectory.start).max() < 1e-15
    # post-actuation decays with the left-half-plane zero
    assert abs(qe[flexible.index(t_end + 0.1)]) < 1e-2 * np.abs(qe).max()
    assert abs(qe[-1]) < 1e-8


def test_internal_dynamics_eigenvalues_are_the_transmission_zeros(model, trajectory):
    for point in (trajectory.start, trajectory.end):
        internal = np.sort_complex(np.linalg.eigvals(internal_dynamics_matrix(model, point)))
        zeros = np.sort_complex(ee_transmission_zeros(model, equilibrium_state(model, *point)))
        assert internal == pytest.approx(zeros, rel=1e-6)


def test_hold_means_are_sample_averages(flexible):
    means = flexible.hold_means(H)
    assert means.shape == (int(round(T_STOP / H)), 2)
    per = int(round(H / flexible.dt))
    k = 450
    block = flexible.u[k * per:(k + 1) * per + 1]
    trapezoid = (block[:-1] + block[1:]).sum(axis=0) / (2 * per)
    assert means[k] == pytest.approx(trapezoid, rel=1e-5)
    with pytest.raises(ValueError):
        flexible.hold_means(1.5e-4)


def test_cache_returns_the_table_without_recomputing(model, trajectory, tmp_path, monkeypatch, flexible):
    calls = []
    real = ffmod.flexible_feedforward

    def counting(*args, **kwargs):
        calls.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(ffmod, "flexible_feedforward", counting)
    first = feedforward(model, trajectory, T_STOP, cache=tmp_path)
    second = feedforward(model, trajectory, T_STOP, cache=tmp_path)
    assert len(calls) == 1
    assert len(list(tmp_path.glob("feedforward-flexible-*.npz"))) == 1
    for name in ("t", "q", "qd", "qdd", "u", "r", "strain"):
        assert np.array_equal(getattr(first, name), getattr(second, name))
        assert np.array_equal(getattr(second, name), getattr(flexible, name))
    # another trajectory is another entry
    other = Trajectory(TrajectoryParameters(*trajectory.start, -0.8, -0.32, 0.2, 0.5))
    feedforward(model, other, T_STOP, cache=tmp_path)
    assert len(calls) == 2
    # no cache: always computed
    feedforward(model, trajectory, T_STOP, cache=False)
    assert len(calls) == 3
