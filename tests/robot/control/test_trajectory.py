"""The desired EE trajectory: analytic derivatives, rest-to-rest conditions, held ends."""
import numpy as np
import pytest

from flexlambda.robot.control.trajectory import Trajectory, TrajectoryParameters, time_law
from flexlambda.cosim.errors import UserError

PAPER = dict(x_ee_start=-0.59, y_ee_start=-0.5, x_ee_end=-0.81, y_ee_end=-0.3, t_m=0.2, T=0.5)


@pytest.fixture(scope="module")
def trajectory() -> Trajectory:
    return Trajectory(TrajectoryParameters.from_mapping(PAPER))


def test_parameters_come_from_a_mapping():
    with pytest.raises(UserError, match="T"):
        TrajectoryParameters.from_mapping({k: v for k, v in PAPER.items() if k != "T"})
    with pytest.raises(UserError, match="positive"):
        TrajectoryParameters.from_mapping({**PAPER, "T": 0.0})


@pytest.mark.parametrize("order", [0, 1, 2, 3])
def test_rest_to_rest_conditions(order):
    s = time_law(np.array([0.0, 1.0]))[order]
    assert s == pytest.approx([0.0, 1.0 if order == 0 else 0.0], abs=1e-12)
    # the polynomial itself (not the clamping) meets them at the ends
    eps = 1e-7
    inner = time_law(np.array([eps, 1 - eps]))[order]
    assert inner == pytest.approx([0.0, 1.0 if order == 0 else 0.0], abs=1e-4)


def test_law_is_monotone_and_symmetric():
    tau = np.linspace(0, 1, 1001)
    s = time_law(tau)
    assert np.all(np.diff(s[0]) >= 0)
    assert s[0] + s[0][::-1] == pytest.approx(np.ones_like(tau), abs=1e-13)


def test_derivatives_match_finite_differences(trajectory):
    t = np.linspace(0.21, 0.69, 97)
    d = 1e-5
    values = trajectory.evaluate(t)
    for k in range(4):
        plus, minus = trajectory.evaluate(t + d)[k], trajectory.evaluate(t - d)[k]
        central = (plus - minus) / (2 * d)
        scale = np.max(np.abs(values[k + 1]))
        assert np.max(np.abs(central - values[k + 1])) < 1e-6 * scale, f"derivative {k + 1}"


def test_held_before_and_after_the_motion(trajectory):
    t = np.array([0.0, 0.1, 0.2, 0.7, 0.8, 5.0])
    pos, *derivatives = trajectory.evaluate(t)
    assert pos[:3] == pytest.approx(np.tile([-0.59, -0.5], (3, 1)), abs=1e-15)
    # (t = 0.7 gives τ = 1 − 1e-16 in floating point: the end is reached to rounding)
    assert pos[3:] == pytest.approx(np.tile([-0.81, -0.3], (3, 1)), abs=1e-14)
    for d in derivatives[:3]:
        assert np.all(np.abs(d) < 1e-12)
    assert np.all(derivatives[3][[0, 1, 4, 5]] == 0.0)  # the snap jumps at the ends, zero outside


def test_moves_along_the_straight_line(trajectory):
    t = np.linspace(0.2, 0.7, 51)
    pos, vel, *_ = trajectory.evaluate(t)
    direction = np.array([-0.22, 0.2])
    normal = np.array([direction[1], -direction[0]])
    assert (pos - [-0.59, -0.5]) @ normal == pytest.approx(np.zeros(len(t)), abs=1e-15)
    assert vel @ normal == pytest.approx(np.zeros(len(t)), abs=1e-15)
    # the peak speed of this law is 35/16 of the mean speed, at mid-motion
    assert np.max(np.linalg.norm(vel, axis=1)) == pytest.approx(35 / 16 * np.linalg.norm(direction) / 0.5)


def test_scalar_time_gives_one_point(trajectory):
    pos, vel, acc, jerk, snap = trajectory.evaluate(0.45)
    assert pos.shape == vel.shape == snap.shape == (2,)
    assert pos == pytest.approx([-0.7, -0.4])


def test_scalar_and_array_evaluation_agree(trajectory):
    t = np.concatenate([np.linspace(0.0, 0.9, 181), [0.2, 0.7, 0.2 + 1e-12]])
    arrays = trajectory.evaluate(t)
    for i, ti in enumerate(t):
        for k, value in enumerate(trajectory.evaluate(float(ti))):
            assert value == pytest.approx(arrays[k][i], rel=1e-12, abs=1e-12), (ti, k)


def test_the_reference_at_all_samples_is_each_instants_to_the_bit(trajectory):
    """at_samples (a controller's path rows in one pass) equals evaluate at each instant as a float, bit for
    bit, before, during and after the motion and at its ends."""
    t = np.concatenate([np.arange(1001) * 1e-3, [0.2, 0.7, 0.2 + 1e-12, 0.7 - 1e-12, -1.0, 5.0]])
    sampled = trajectory.at_samples(t)
    for i, ti in enumerate(t):
        one = trajectory.evaluate(float(ti))
        for k in range(5):
            assert sampled[k][i].tobytes() == one[k].tobytes(), (ti, k)
