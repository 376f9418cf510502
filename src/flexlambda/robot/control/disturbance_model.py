"""The disturbance model of ``nlc-kf`` and the steady-state gain of its filter (design time).

The filter (control/nlc_kf.py) estimates, beside the plant's independent state
x = [s1, s2, qe, s1', s2', qe'], what acts on the robot that its model does not
know, as the generalized force it exerts:

- d (2): a force on each cart, a random walk (friction, mostly;
  ``kf_cart_drift`` N/s RMS);
- e (n): a modal force on the elastic coordinates, a random walk
  (``kf_load_drift``): the bending part of a load at the EE (a constant EE
  force f gives J^T f, whose cart part d takes up and whose modal part e);
- s (2) and its quadrature (2): the EE force's sine, an undamped oscillator at
  the load's frequency (``kf_sine_omega``) with white increments
  (``kf_sine_drift``), as a force vector at the EE.

Together d and e span the generalized forces on [s1, s2, qe]: any constant
disturbance is one point of that space, so nothing in it is ambiguous (an EE
force vector besides d would be: 4 constants for 3 coordinates). The gain is
the stationary Kalman gain of the model linearized at rest at the design pose
and sampled with the hold (as for the state estimator, docs/control.md §6),
with the gauges trusted less than their noise (``kf_gauge_noise``) so that it
rolls off where unmodelled modes show in the strain.
"""
from __future__ import annotations

import numpy as np

from ...cosim.errors import UserError
from ..model.linearize import hold_sampled, linearize
from ..model.robot import RobotModel

PARAMETERS = {"drift": "kf_cart_drift", "force_noise": "estimator_force_noise",
              "ee_force_noise": "estimator_ee_force_noise", "load_drift": "kf_load_drift",
              "omega": "kf_sine_omega", "sine_drift": "kf_sine_drift", "gauge_noise": "kf_gauge_noise"}


def weights_from(params: dict) -> dict:
    try:
        w = {key: float(params[name]) for key, name in PARAMETERS.items()}
    except (KeyError, ValueError) as exc:
        raise UserError(f"controller: missing or bad parameter {exc.args[0]} (nlc-kf's filter)") from None
    if not (all(v > 0 and np.isfinite(v) for k, v in w.items() if k != "ee_force_noise")
            and w["ee_force_noise"] >= 0):
        raise UserError("controller: nlc-kf's filter parameters must be positive numbers")
    return w


def oscillator(omega: float, h: float) -> np.ndarray:
    """The sine's states [s (2), s'/omega (2)] over one sample."""
    c, s = np.cos(omega * h), np.sin(omega * h)
    return np.block([[c * np.eye(2), s * np.eye(2)], [-s * np.eye(2), c * np.eye(2)]])


def input_columns(model: RobotModel, x0: np.ndarray, T: np.ndarray, eps: float = 1e-6):
    """dx'/du (carts), dx'/de (a modal force on each elastic coordinate), dx'/df_ee at rest at x0.

    The plant's accelerations are M_r^-1 times the generalized force on the
    independent coordinates: a cart force u gives [u, 0], an EE force f gives
    (J T)^T f. From the columns of u and f (central differences of the
    right-hand side) M_r^-1 follows, hence the modal columns M_r^-1 [0; I].
    """
    m = 2 + model.n
    lin = linearize(model, x0)
    G_ee = np.column_stack([(model.state_derivative(x0, (0.0, 0.0), e) - model.state_derivative(x0, (0.0, 0.0), -e))
                            / (2 * eps) for e in np.eye(2) * eps])
    _, J, _ = model.ee(model.expand(x0)[0])
    W = np.hstack([np.vstack([np.eye(2), np.zeros((model.n, 2))]), (J @ T).T])  # generalized forces (m x 4)
    if np.linalg.matrix_rank(W) < m:
        raise UserError("controller: nlc-kf models at most two elastic modes (the EE force cannot reach more)")
    Minv = np.hstack([lin.B, G_ee])[m:] @ np.linalg.pinv(W)  # M_r^-1 (velocity rows)
    E_modal = np.vstack([np.zeros((m, model.n)), Minv[:, 2:]])
    return lin, E_modal, G_ee


def filter_gain(model: RobotModel, h: float, x0: np.ndarray, T: np.ndarray, C: np.ndarray, R: np.ndarray,
                w: dict) -> tuple[np.ndarray, np.ndarray]:
    """K (nz x 6) and the closed filter's matrix (I - K C_z) A_z, z = [x, d, e, s, s'/omega]."""
    from scipy.linalg import solve_discrete_are

    lin, E_modal, G_ee = input_columns(model, x0, T)
    n = model.n
    Ad, Gd = hold_sampled(lin.A, np.hstack([lin.B, E_modal, G_ee]), h)
    Bd, Emd, Eed = Gd[:, :2], Gd[:, 2:2 + n], Gd[:, 2 + n:]
    nx = Ad.shape[0]
    nd = 2 + n + 4
    nz = nx + nd
    Az = np.eye(nz)
    Az[:nx, :nx] = Ad
    Az[:nx, nx:nx + 2] = Bd
    Az[:nx, nx + 2:nx + 2 + n] = Emd
    Az[:nx, nx + 2 + n:nx + 4 + n] = Eed
    Az[nx + 2 + n:, nx + 2 + n:] = oscillator(w["omega"], h)
    Cz = np.hstack([C, np.zeros((C.shape[0], nd))])
    Wx = np.diag([w["force_noise"] ** 2] * 2 + [w["ee_force_noise"] ** 2] * 2)
    Q = np.zeros((nz, nz))
    Gw = np.hstack([Bd, Eed])
    Q[:nx, :nx] = Gw @ Wx @ Gw.T
    Q[nx:nx + 2, nx:nx + 2] = (w["drift"] * h) ** 2 * np.eye(2)
    Q[nx + 2:nx + 2 + n, nx + 2:nx + 2 + n] = (w["load_drift"] * h) ** 2 * np.eye(n)
    Q[nx + 2 + n:, nx + 2 + n:] = (w["sine_drift"] * h) ** 2 * np.eye(4)
    P = solve_discrete_are(Az.T, Cz.T, 0.5 * (Q + Q.T), R)
    K = P @ Cz.T @ np.linalg.inv(Cz @ P @ Cz.T + R)
    closed = (np.eye(nz) - K @ Cz) @ Az
    if np.abs(np.linalg.eigvals(closed)).max() >= 1.0:
        raise UserError("controller: nlc-kf's filter design is not stable; change kf_load_drift, kf_sine_drift "
                        "or kf_gauge_noise")
    return K, closed
