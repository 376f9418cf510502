"""Monolithic simulation of the robot's DAE with inputs given as functions.

``forces(t, q, qd) -> (F_cart, f_ee)`` gives the forces on the carts (drive
plus friction, N) and on the end-effector (N). Two integrators:

- :func:`simulate` holds the forces over each ``step`` (a sampled controller's
  zero-order hold) and advances the plant's own fixed-step kernel;
- :func:`simulate_adaptive` evaluates the forces continuously with a tight
  adaptive Runge-Kutta (DOP853): the yardstick for accuracy checks.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
from scipy.integrate import solve_ivp

from .plant import Plant
from .robot import RobotModel

Forces = Callable[[float, np.ndarray, np.ndarray], tuple]


@dataclass
class Trajectory:
    t: np.ndarray
    x: np.ndarray  # independent states, one row per time
    q: np.ndarray
    qd: np.ndarray
    r_ee: np.ndarray
    strain: np.ndarray


def _trajectory(model: RobotModel, t, xs) -> Trajectory:
    qs, qds, rs, eps = [], [], [], []
    for x in xs:
        q, qd = model.expand(x)
        qs.append(q)
        qds.append(qd)
        rs.append(model.ee(q)[0])
        eps.append(model.strain(q))
    return Trajectory(np.asarray(t), np.asarray(xs), np.asarray(qs), np.asarray(qds), np.asarray(rs),
                      np.asarray(eps))


def simulate(model: RobotModel, x0, t_end: float, forces: Forces, *, step: float = 1e-3,
             internal_step: float = 2.5e-4, t0: float = 0.0) -> Trajectory:
    """Forces sampled at each step start and held (zero-order hold)."""
    if not step > 0 or not t_end > t0:
        raise ValueError("need step > 0 and t_end > t0")
    plant = Plant(model, x0, internal_step)
    n_steps = int(round((t_end - t0) / step))
    ts, xs = [t0], [plant.x.copy()]
    for k in range(n_steps):
        t = t0 + k * step
        F, fee = forces(t, plant.q, plant.qd)
        plant.advance(step, F, fee)
        ts.append(t0 + (k + 1) * step)
        xs.append(plant.x.copy())
    return _trajectory(model, ts, xs)


def simulate_adaptive(model: RobotModel, x0, t_end: float, forces: Forces, *, t0: float = 0.0,
                      t_eval=None, hold: float | None = None, rtol: float = 1e-11, atol: float = 1e-13
                      ) -> Trajectory:
    """Forces evaluated continuously (or, with ``hold``, sampled and held like
    :func:`simulate` does, integrating each hold interval on its own), DOP853
    at tight tolerances."""

    def rhs(t, x):
        q, qd = model.expand(x)
        F, fee = forces(t, q, qd)
        return model.state_derivative(x, F, fee)

    def integrate(fun, span, x, evaluate=None):
        sol = solve_ivp(fun, span, x, method="DOP853", rtol=rtol, atol=atol, t_eval=evaluate)
        if not sol.success:
            raise RuntimeError(f"integration failed: {sol.message}")
        return sol

    x0 = np.asarray(x0, float)
    if hold is None:
        sol = integrate(rhs, (t0, t_end), x0, t_eval)
        return _trajectory(model, sol.t, sol.y.T)
    n_steps = int(round((t_end - t0) / hold))
    ts, xs, x = [t0], [x0], x0
    for k in range(n_steps):
        ta, tb = t0 + k * hold, t0 + (k + 1) * hold
        q, qd = model.expand(x)
        F, fee = forces(ta, q, qd)
        x = integrate(lambda t, y: model.state_derivative(y, F, fee), (ta, tb), x).y[:, -1]
        ts.append(tb)
        xs.append(x)
    return _trajectory(model, ts, xs)
