"""The sampled loop of a one-mode controller on a plant of more modes, linearized at rest at a pose.

What decides whether eq. (5)'s law on the state estimator (control/estimators.py)
survives the link's modes it does not model (spillover; docs/control.md §4):
deviations from rest at the pose, sample k,

    plant      x_{k+1} = A_p x_k + B_p u_k            the plant's own n modes, sampled with the hold
    sensors    y_k = C_p x_k                          encoders and gauges (every mode's strain), exact
    estimator  z_k = (I - K C_z)(A_z z_{k-1} + B_z u_{k-1}) + K y_k
                                                     the one-mode filter, its model linearized at the pose
    law        u_k = -L x_hat_k                       eq. (5) at rest at the pose, with the given gains

The observers of nlc-dob and nlc-mdob and nlc-kf's filter are not in it: the
loop is nlc's, the one they all share. bench/bench_plant_modes.py --loop
prints its least damped poles along the path.
"""
from __future__ import annotations

import numpy as np

from ..control.controllers import NonlinearController
from ..control.estimators import filter_model, measurement_matrix
from ..model.linearize import hold_sampled, linearize
from ..model.plant import equilibrium_state
from ..model.robot import RobotModel
from ..model.sensors import SensorParameters


def law_matrix(controller: NonlinearController, x0: np.ndarray, gains: np.ndarray, eps: float = 1e-7) -> np.ndarray:
    """L (2 x nx) with du = -L dx: eq. (5) at the independent state x0 at rest, towards x0 itself."""
    model = controller.model
    q0, qd0 = model.expand(x0)
    still = np.zeros(model.nq)
    L = np.empty((2, len(x0)))
    for i, dx in enumerate(np.eye(len(x0)) * eps):
        up, down = model.expand(x0 + dx), model.expand(x0 - dx)
        L[:, i] = -(controller.law(*up, q0, qd0, still, gains=gains)
                    - controller.law(*down, q0, qd0, still, gains=gains)) / (2 * eps)
    return L


def sampled_loop(plant_params: dict, controller: NonlinearController, pose, gains: np.ndarray) -> np.ndarray:
    """The closed loop's transition matrix on [x_p, z] (plant state, estimator state) at rest at ``pose``.

    ``plant_params``: the plant's parameters (its robot's, its ``n_modes``, its sensors');
    ``controller``: a controller on the sensors (its estimator, its model).
    """
    h, estimator, model = controller.h, controller.estimator, controller.model
    plant = RobotModel(plant_params)
    lin = linearize(plant, equilibrium_state(plant, *pose))
    Ap, Bp = hold_sampled(lin.A, lin.B, h)
    gauges = SensorParameters.from_mapping(plant_params).gauges(plant)
    Cp = measurement_matrix(plant, gauges)
    x0 = equilibrium_state(model, *pose)
    own = linearize(model, x0)
    Ad, Bd = hold_sampled(own.A, own.B, h)
    nx = Ad.shape[0]
    Az, Bz, Cz = filter_model(Ad, Bd, estimator.C)
    K = estimator.K
    correct = np.eye(nx + 2) - K @ Cz
    LS = np.hstack([law_matrix(controller, x0, gains), np.zeros((2, 2))])  # the law reads x_hat, not d
    # u_k = -LS z_k; z_k from z_{k-1}, u_{k-1} and y_k = Cp (Ap x_{k-1} + Bp u_{k-1})
    return np.block([[Ap, -Bp @ LS],
                     [K @ Cp @ Ap, correct @ (Az - Bz @ LS) - K @ Cp @ Bp @ LS]])


def continuous_poles(transition: np.ndarray, h: float) -> np.ndarray:
    """The loop's poles as continuous rates s = ln(z) / h [1/s] (one of each conjugate pair)."""
    s = np.log(np.linalg.eigvals(transition).astype(complex)) / h
    return s[s.imag >= 0]


def least_damped(poles: np.ndarray, band=(0.0, np.inf)) -> complex:
    """The pole with the largest real part among those of frequency |Im s| / 2 pi in ``band`` [Hz]."""
    f = poles.imag / (2 * np.pi)
    inside = poles[(f >= band[0]) & (f <= band[1])]
    return complex(inside[np.argmax(inside.real)])
