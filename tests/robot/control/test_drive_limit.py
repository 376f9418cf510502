"""The drive limit: every controller's command within u_max, anti-windup, the summary's figures.

- at states that ask for far more, every controller commands at most u_max per drive;
- nlc-dob's observer stops integrating into a limit (conditional integration);
- nlc-mdob's observer is fed the force the drives applied;
- with the default 150 N, the ideal-measurement runs are the unlimited ones, bit for bit
  (no run of the study asks for more: the peak is 139 N);
- summary.json's u_peak and time_at_limit_s.
"""
import numpy as np
import pytest

from flexlambda.robot.control.controllers import KINDS, build_controller
from flexlambda.robot.model.robot import RobotModel
from flexlambda.robot.parameters import load_parameter_set
from flexlambda.robot.study.metrics import drive_metrics
from flexlambda.robot.study.reference import run_reference
from flexlambda.robot.study.system import component_parameters

H = 1e-3
LIMIT = 20.0


@pytest.fixture(scope="module")
def model():
    return RobotModel(load_parameter_set("robot"))


@pytest.fixture(scope="module")
def make(model):
    params = {**load_parameter_set("robot"), **load_parameter_set("sensors"), **load_parameter_set("gains"),
              **load_parameter_set("controller"), "sample_time": H}

    def make(kind, u_max=LIMIT):
        return build_controller({**params, "controller": kind, "u_max": u_max}, model=model)
    return make


def far_off(model, table, rng):
    """A state 2 mm and 50 mm/s off the desired one at a random instant of the motion."""
    t = round(rng.uniform(0.25, 0.65) / H) * H
    q_d, qd_d, _, _ = table.sample(t)
    x = model.state_from(q_d, qd_d) + np.r_[rng.normal(0, 2e-3, 3), rng.normal(0, 5e-2, 3)]
    q, qd = model.expand(x)
    return t, q, qd


@pytest.mark.parametrize("kind", KINDS)
def test_every_controller_stays_within_the_limit(make, model, kind):
    c, free = make(kind), make(kind, u_max=1e12)
    rng = np.random.default_rng(4)
    asked = 0.0
    for _ in range(30):
        t, q, qd = far_off(model, c.table, rng)
        u, want = c.update(t, q, qd), free.update(t, q, qd)
        assert np.all(np.abs(u) <= LIMIT)
        if kind not in ("nlc-dob", "nlc-mdob", "nlc-kf", "lq-kf"):  # (the observers' states part ways at the first limited sample)
            assert np.allclose(u, np.clip(want, -LIMIT, LIMIT), rtol=0, atol=1e-9)
        asked = max(asked, np.abs(want).max())
    if kind != "ff":  # the feedforward alone needs 23 N at most
        assert asked > LIMIT


def test_the_paper_observer_does_not_integrate_into_the_limit(make, model):
    c = make("nlc-dob")
    rng = np.random.default_rng(8)
    checked = 0
    for _ in range(40):
        t, q, qd = far_off(model, c.table, rng)
        before = c.observer.d_hat
        free = make("nlc-dob", u_max=1e12)
        free.observer.set_state({"d_hat": before})
        want = free.update(t, q, qd)
        advanced = free.observer.d_hat
        c.update(t, q, qd)
        after = c.observer.d_hat
        for i in range(2):
            into = (want[i] > LIMIT and advanced[i] < before[i]) or (want[i] < -LIMIT and advanced[i] > before[i])
            assert after[i] == (before[i] if into else advanced[i])
            checked += into
    assert checked > 5


def test_the_momentum_observer_sees_the_applied_force(make, model):
    c = make("nlc-mdob")
    t, q, qd = far_off(model, c.table, np.random.default_rng(2))
    u = c.update(t, q, qd)
    assert np.any(np.abs(u) == LIMIT)
    assert np.array_equal(c.observer._u, u)  # committed: the limited command


def test_the_150_N_limit_leaves_the_ideal_runs_unchanged():
    params = component_parameters("ee_force", "nlc-mdob")  # the study's largest force, 139 N
    limited = run_reference(params, lyapunov=False)
    params["controller"]["u_max"] = 1e12
    free = run_reference(params, lyapunov=False)
    for name, column in free.columns.items():
        assert np.array_equal(limited.columns[name], column), name
    assert limited.summary["u_peak"] == pytest.approx(139.1, abs=0.1)
    assert limited.summary["time_at_limit_s"] == 0.0


def test_a_tight_limit_shows_in_the_summary():
    params = component_parameters("ee_force", "nlc", overrides=["controller.u_max=60"])
    summary = run_reference(params, lyapunov=False).summary
    assert summary["u_peak"] == 60.0 and summary["u_max"] == 60.0
    assert 0.001 <= summary["time_at_limit_s"] < 0.9


def test_drive_metrics():
    t = np.arange(6) * 1e-3
    got = drive_metrics(t, [0, 10, 10, -3, 0, 10], [0, 0, -5, -10, 0, 0], 10.0)
    # rows 1, 2, 3 count (each for the step after it); row 5, the last, for none
    assert got == {"u_peak": 10.0, "u_max": 10.0, "time_at_limit_s": pytest.approx(3e-3)}
