"""The gains of ``lq-kf`` (design time): an LQ regulator of the EE error along the path, per sample.

The plant is linearized about the feedforward motion at every sample (the
state of the flexible feedforward at the sample's midpoint, with its force)
and discretized exactly for inputs held over the sample, as the bound of
study/performance_bound.py does; its deviation from the feedforward,
dx = x - x_ff, obeys

    dx_{k+1} = Phi_k dx_k + Gamma_k du_k + G_k w_k,    w_{k+1} = A_w w_k,

w the disturbance of nlc-kf's filter (control/disturbance_model.py:
w = [d (2), e (n), s (2), s'/omega (2)], a force on each cart, a modal
force, the EE force's sine). The last input du_{k-1} is a state too, so
that the cost can weigh the input's change. The cost:

    J = sum_k |C_k dx_k|^2 / ee_error^2 + |s'_k|^2 / speed^2 + |qe'_k|^2 / elastic_rate^2
              + |du_k|^2 / force^2 + |du_k - du_{k-1}|^2 / (force_rate h)^2,

C_k the EE position's row at the sample instant; the rates' weights keep
the zero dynamics of the EE output damped, the change's weight rolls the
feedback off at high frequency (the gauge noise, the modes not modelled).
Minimized over du with w known (its estimate is the filter's): a backward
Riccati recursion on the augmented state [dx; du_{k-1}; w] gives
du_k = K_k [dx_k; du_{k-1}; w_k]; its w part is the disturbance's
feedforward that the same cost makes optimal (output regulation), which
does not invert the right-half-plane zero of the EE output (about
+90 rad/s): the LQ never cancels it. The w block of the Riccati matrix is
never needed (w is not controllable, B has no w rows): only P and P_xw are
carried. The recursion starts at the end of the table from the stationary
solution at the end pose (DARE for P, a Stein equation for P_xw), so after
the motion the gain is the stationary one.
"""
from __future__ import annotations

import numpy as np

from ...cosim.errors import UserError
from ..model.linearize import hold_sampled, linearize
from ..model.robot import RobotModel
from .disturbance_model import input_columns, oscillator
from .feedforward import FeedforwardTable
from .observers import coordinate_map_at

PARAMETERS = {"ee_error": "lq_ee_error", "speed": "lq_speed", "elastic_rate": "lq_elastic_rate", "force": "lq_force",
              "force_rate": "lq_force_rate", "modal_feedforward": "lq_modal_feedforward"}


def weights_from(params: dict) -> dict:
    try:
        w = {key: float(params[name]) for key, name in PARAMETERS.items()}
    except (KeyError, ValueError) as exc:
        raise UserError(f"controller: missing or bad parameter {exc.args[0]} (lq-kf's design)") from None
    if not all(v > 0 and np.isfinite(v) for v in w.values()):
        raise UserError("controller: the lq_* weights must be positive numbers")
    return w


def sampled_path(model: RobotModel, table: FeedforwardTable, h: float, rows: int, omega: float):
    """Phi, Gamma, G (the disturbance's columns), C, x_ff, u_ff (the held force) and w_ff at each of ``rows``
    samples.

    w_ff is the disturbance [d, e] under which ``model`` follows the table's
    motion with the table's force: zero when the table is the model's own; when
    the design's EE mass differs from the table's model, the inertial force of
    the difference, which the filter then learns along the path and the law
    must not compensate. A sample whose midpoint state and force equal the
    previous one's (at rest before and after the motion) reuses its matrices.
    """
    per = int(round(h / table.dt))
    last = len(table.t) - 1
    n, nx = model.n, model.state_size
    nw = 2 + n + 4
    holds = table.hold_means(h)
    Phi, Gamma = np.empty((rows, nx, nx)), np.empty((rows, nx, 2))
    G, C = np.zeros((rows, nx, nw)), np.empty((rows, 2, nx))
    x_ff, u_ff, w_ff = np.empty((rows, nx)), np.empty((rows, 2)), np.zeros((rows, nw))
    m = 2 + n
    independent = np.r_[0, 1, 4:model.nq]
    previous = None
    for k in range(rows):
        i, mid = min(k * per, last), min(k * per + per // 2, last)
        x_ff[k] = model.state_from(table.q[i], table.qd[i])
        u_ff[k] = holds[min(k, len(holds) - 1)]
        x_mid = model.state_from(table.q[mid], table.qd[mid])
        key = np.concatenate([x_mid, table.u[mid], x_ff[k]])
        if previous is not None and np.array_equal(key, previous):
            Phi[k], Gamma[k], G[k], C[k], w_ff[k] = Phi[k - 1], Gamma[k - 1], G[k - 1], C[k - 1], w_ff[k - 1]
            continue
        previous = key
        lin = linearize(model, x_mid, table.u[mid])
        _, E_modal, G_ee = input_columns(model, x_mid, coordinate_map_at(model, model.expand(x_mid)[0]))
        Phi[k], Gd = hold_sampled(lin.A, np.hstack([lin.B, E_modal, G_ee]), h)
        Gamma[k] = Gd[:, :2]
        G[k, :, :2 + n] = np.hstack([Gd[:, :2], Gd[:, 2:2 + n]])  # d on the carts, e on the mode
        G[k, :, 2 + n:4 + n] = Gd[:, 2 + n:]  # the sine, held over the sample as the filter predicts it
        C[k] = linearize(model, x_ff[k], u_ff[k]).C
        # M_r^-1 = [the cart columns, the modal columns] (velocity rows); w_ff = M_r (p''_table - p''_model)
        Minv = np.hstack([lin.B[m:], E_modal[m:]])
        shortfall = table.qdd[mid][independent] - model.state_derivative(x_mid, u_ff[k])[m:]
        w_ff[k, :m] = np.linalg.solve(Minv, shortfall)
    A_w = np.eye(nw)
    A_w[2 + n:, 2 + n:] = oscillator(omega, h)
    return Phi, Gamma, G, C, x_ff, u_ff, w_ff, A_w


def augmented(Phi, Gamma, G, C):
    """The sampled plant with the last input as a state: [dx_{k+1}; du_k] from [dx_k; du_{k-1}] and du_k."""
    nx = Phi.shape[0]
    Pa = np.zeros((nx + 2, nx + 2))
    Pa[:nx, :nx] = Phi
    return Pa, np.vstack([Gamma, np.eye(2)]), np.vstack([G, np.zeros((2, G.shape[1]))]), np.hstack([C, np.zeros((2, 2))])


def cost(model: RobotModel, C: np.ndarray, w: dict, h: float):
    """Q, R, N of the stage cost xa^T Q xa + 2 xa^T N du + du^T R du on xa = [dx; du_{k-1}].

    The EE error, the rates, the input and the input's change over the sample
    (whose weight rolls the feedback off at high frequency).
    """
    m = 2 + model.n
    nx = 2 * m
    S = np.zeros(nx)
    S[m:m + 2] = 1.0 / w["speed"] ** 2  # the carts' rates
    S[m + 2:] = 1.0 / w["elastic_rate"] ** 2  # the modes' rates
    Rr = np.eye(2) / (w["force_rate"] * h) ** 2
    Q = np.zeros((nx + 2, nx + 2))
    Q[:nx, :nx] = C.T @ C / w["ee_error"] ** 2 + np.diag(S)
    Q[nx:, nx:] = Rr
    N = np.vstack([np.zeros((nx, 2)), -Rr])
    return Q, np.eye(2) / w["force"] ** 2 + Rr, N


def riccati_step(P, Pxw, Phi, Gamma, G, A_w, Q, R, N):
    """One step back: the gain [K_x, K_w] and P, P_xw of the sample before."""
    PG = P @ G + Pxw @ A_w
    S = R + Gamma.T @ P @ Gamma
    Kx = -np.linalg.solve(S, Gamma.T @ P @ Phi + N.T)
    Kw = -np.linalg.solve(S, Gamma.T @ PG)
    A_cl = Phi + Gamma @ Kx
    P_new = Q + Phi.T @ P @ Phi + (Phi.T @ P @ Gamma + N) @ Kx
    return np.hstack([Kx, Kw]), 0.5 * (P_new + P_new.T), A_cl.T @ PG


def stationary(Phi, Gamma, G, A_w, Q, R, N):
    """P (DARE) and P_xw (P_xw = A_cl^T (P G + P_xw A_w), a Stein equation) at a fixed point."""
    from scipy.linalg import solve_discrete_are

    P = solve_discrete_are(Phi, Gamma, Q, R, s=N)
    Kx = -np.linalg.solve(R + Gamma.T @ P @ Gamma, Gamma.T @ P @ Phi + N.T)
    A_cl = Phi + Gamma @ Kx
    nx, nw = G.shape
    # vec(X) - (A_w^T kron A_cl^T) vec(X) = vec(A_cl^T P G), column-major vec
    lhs = np.eye(nx * nw) - np.kron(A_w.T, A_cl.T)
    Pxw = np.linalg.solve(lhs, (A_cl.T @ P @ G).reshape(-1, order="F")).reshape(nx, nw, order="F")
    return P, Pxw


def stationary_gain(model: RobotModel, Phi, Gamma, G, C, A_w, w: dict, h: float) -> np.ndarray:
    """The gain [K_x, K_u, K_w] of a fixed sampled plant (for an analysis at one pose)."""
    Pa, Ga, Wa, Ca = augmented(Phi, Gamma, G, C)
    Q, R, N = cost(model, Ca[:, :-2], w, h)
    P, Pxw = stationary(Pa, Ga, Wa, A_w, Q, R, N)
    return riccati_step(P, Pxw, Pa, Ga, Wa, A_w, Q, R, N)[0]


def tracking_gains(model: RobotModel, table: FeedforwardTable, h: float, rows: int, params: dict,
                   omega: float) -> dict[str, np.ndarray]:
    """K (rows, 2, nx + 2 + nw) with du_k = K_k [x_k - x_ff_k; du_{k-1}; w_k - w_ff_k], and x_ff, u_ff, w_ff at
    each sample."""
    w = weights_from(params)
    Phi, Gamma, G, C, x_ff, u_ff, w_ff, A_w = sampled_path(model, table, h, rows, omega)
    nx, nw = G.shape[1:]
    K = np.empty((rows, 2, nx + 2 + nw))
    plant = [augmented(Phi[-1], Gamma[-1], G[-1], C[-1])]
    P, Pxw = stationary(*plant[0][:3], A_w, *cost(model, C[-1], w, h))
    for k in range(rows - 1, -1, -1):
        Pa, Ga, Wa, _ = augmented(Phi[k], Gamma[k], G[k], C[k])
        K[k], P, Pxw = riccati_step(P, Pxw, Pa, Ga, Wa, A_w, *cost(model, C[k], w, h))
    # only a share of the modal load's optimal feedforward: with an EE lighter than the design's the
    # filter takes the missing inertia for a modal load, and its full feedforward closes a loop through it
    # (docs/control.md §10); the share leaves P, P_xw and every other column as they are
    K[:, :, nx + 2 + 2:nx + 2 + 2 + model.n] *= w["modal_feedforward"]
    return {"gains": K, "x_ff": x_ff, "u_ff": u_ff, "w_ff": w_ff}
