"""Gain design: K_P, K_D of the nonlinear controller by LQR, H and P of the observer.

The paper leaves K_P, K_D to "the LQR method or tuning by hand". Here the LQR
is solved for the plant linearized at a design pose (independent state
x = [s1, s2, qe, s1', s2', qe'], inputs u), and the gains of eq. (5) are
chosen so that the linearization of the control law at that pose is exactly
the LQR state feedback:

    du = -B_u^+ (df/dx) dx - B_u^+ M (K_P T dp + K_D T dp')  ==  -K_lqr dx,

with T = dq/dp the map from independent to full coordinates. Solving this for
K_P, K_D (the minimum-norm solution, through (B_u^+ M)^+ and T^+) gives full
nq x nq matrices: the elastic coordinate's error feeds the drives, which the
stability of the non-minimum-phase loop needs. Away from the design pose the
law's M(q) and f(q, qd) keep the loop close to the designed one.

On the sensors the laws blend, over the path's last part, into rest gains
K_PR, K_DR: the same design at the path's end with a lower drive-force
weight, whose cart loop stays clear of the link's third mode (spillover,
docs/control.md §4; control/controllers.py blends them).

The values are written into ssp/gains.ssv by ``python -m
flexlambda.robot.control.gains`` (so the design is in code, its result in the
parameter files, as the project keeps parameters).
"""
from __future__ import annotations

import numpy as np
from scipy.linalg import solve_continuous_are

from ..model.plant import equilibrium_state
from .design import DESIGN
from ..model.robot import RobotModel


def linearize(model: RobotModel, x0: np.ndarray, eps: float = 1e-7):
    """A, B of the independent state and C of the EE position at x0 (inputs zero)."""
    N = len(x0)
    A, B, C = np.zeros((N, N)), np.zeros((N, 2)), np.zeros((2, N))
    y = lambda x: model.ee(model.expand(x)[0])[0]  # noqa: E731
    for i in range(N):
        dx = np.zeros(N)
        dx[i] = eps
        A[:, i] = (model.state_derivative(x0 + dx) - model.state_derivative(x0 - dx)) / (2 * eps)
        C[:, i] = (y(x0 + dx) - y(x0 - dx)) / (2 * eps)
    for k in range(2):
        du = np.zeros(2)
        du[k] = eps
        B[:, k] = (model.state_derivative(x0, du) - model.state_derivative(x0, -du)) / (2 * eps)
    return A, B, C


def coordinate_map(model: RobotModel, x0: np.ndarray, eps: float = 1e-7) -> np.ndarray:
    """T = dq/dp (nq x (2 + n)) at x0."""
    m = 2 + model.n
    T = np.zeros((model.nq, m))
    for i in range(m):
        dx = np.zeros(len(x0))
        dx[i] = eps
        T[:, i] = (model.expand(x0 + dx)[0] - model.expand(x0 - dx)[0]) / (2 * eps)
    return T


def lqr(A, B, Q, R) -> np.ndarray:
    P = solve_continuous_are(A, B, Q, R)
    return np.linalg.solve(R, B.T @ P)


def design_nlc_gains(model: RobotModel, pose, *, ee_error: float = 1e-3, ee_speed: float = 0.05,
                     elastic: float = 1e-3, force: float = 10.0):
    """K_P, K_D (nq x nq) reproducing an LQR at ``pose``.

    Bryson's rule: the LQR weighs the EE position error against ``ee_error``
    [m], the EE speed against ``ee_speed`` [m/s], the elastic coordinates
    against ``elastic`` and the drive forces against ``force`` [N].
    """
    x0 = equilibrium_state(model, *pose)
    A, B, Cee = linearize(model, x0)
    m = 2 + model.n
    Cv = np.hstack([np.zeros((2, m)), Cee[:, :m]])  # EE velocity at rest
    Q = Cee.T @ Cee / ee_error**2 + Cv.T @ Cv / ee_speed**2
    Q[2:m, 2:m] += np.eye(model.n) / elastic**2
    R = np.eye(2) / force**2
    K_lqr = lqr(A, B, Q, R)

    # The law's own dependence on the state (its -B_u^+ f term), linearized.
    q0, qd0 = model.expand(x0)
    M, f0, Bu = model.reduced(q0, qd0)
    Bp = np.linalg.pinv(Bu)
    F = np.zeros((model.nq, len(x0)))
    eps = 1e-7
    for i in range(len(x0)):
        dx = np.zeros(len(x0))
        dx[i] = eps
        fp = model.reduced(*model.expand(x0 + dx))[1]
        fm = model.reduced(*model.expand(x0 - dx))[1]
        F[:, i] = (fp - fm) / (2 * eps)
    target = K_lqr - Bp @ F  # what B_u^+ M [K_P T, K_D T] must equal
    T = coordinate_map(model, x0)
    G = np.linalg.pinv(Bp @ M)
    Tp = np.linalg.pinv(T)
    K_P = G @ target[:, :m] @ Tp
    K_D = G @ target[:, m:] @ Tp
    return K_P, K_D, K_lqr, (A, B)


def closed_loop_eigenvalues(A, B, K) -> np.ndarray:
    return np.linalg.eigvals(A - B @ K)


def design_dob(model: RobotModel, pose, stiffness: float):
    """H, P of the paper's observer, eq. (15): d_hat' = H^-1 M_a^-T P e_a'.

    With P = I, H = M_a^-T / k makes the observer integrate the actuated
    velocity error with gain k (in N/m): d_hat = k e_a when M_a is constant,
    i.e. the observer adds stiffness k to the actuated joints.
    """
    x0 = equilibrium_state(model, *pose)
    q0, qd0 = model.expand(x0)
    M, _, _ = model.reduced(q0, qd0)
    Ma = M[:2, :2]
    P = np.eye(2)
    H = np.linalg.inv(Ma).T / stiffness
    return H, P


# -- the design as it is shipped in ssp/gains.ssv (its targets: control/design.py) --------


def shipped_gains(model: RobotModel) -> dict:
    """Every gain of every controller, by the procedures above (the rest gains at the end of the
    shipped path, controller.ssv)."""
    from ..parameters import load_parameter_set

    d = DESIGN
    path = load_parameter_set("controller")
    rest_pose = (float(path["x_ee_end"]), float(path["y_ee_end"]))
    K_P, K_D, _, _ = design_nlc_gains(model, d["pose"], ee_error=d["ee_error"], ee_speed=d["ee_speed"],
                                      elastic=d["elastic"], force=d["force"])
    H, P = design_dob(model, d["pose"], d["dob_stiffness"])
    K_PR, K_DR, _, _ = design_nlc_gains(model, rest_pose, ee_error=d["ee_error"], ee_speed=d["ee_speed"],
                                        elastic=d["elastic"], force=d["rest_force"])
    values = {"fl_omega": d["fl_omega"], "fl_zeta": d["fl_zeta"], "observer_tau": d["observer_tau"],
              "load_tau": d["load_tau"], "rest_blend_from": d["rest_blend_from"],
              "rest_blend_to": d["rest_blend_to"]}
    for name, mat in (("KP", K_P), ("KD", K_D), ("H", H), ("P", P), ("KPR", K_PR), ("KDR", K_DR)):
        for (r, c), v in np.ndenumerate(mat):
            values[f"{name}_{r + 1}_{c + 1}"] = float(v)
    # The rest gains are baked into the native Controller's blob, which checks them against its
    # parameters as the modelDescription states them: to 16 significant digits.
    for name in values:
        if name.startswith(("KPR_", "KDR_")):
            values[name] = float(f"{values[name]:.16g}")
    return values


_UNITS = {"fl_omega": "rad/s", "observer_tau": "s", "load_tau": "s"}


def write_gains_ssv(path, values: dict) -> None:
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             "<!-- Generated by `python -m flexlambda.robot.control.gains` (control/gains.py): the LQR-based",
             "     K_P, K_D of eq. (5), H and P of eq. (15), and the other controllers' gains; KPR, KDR the",
             "     rest gains eq. (5) blends into at the path's end on the sensors (rest_blend_from/to). -->",
             '<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"',
             '                  xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"',
             '                  version="1.0" name="gains">', "  <ssv:Parameters>"]
    for name, value in values.items():
        unit = f' unit="{_UNITS[name]}"' if name in _UNITS else ""
        lines.append(f'    <ssv:Parameter name="{name}"><ssv:Real value="{value!r}"{unit}/></ssv:Parameter>')
    lines += ["  </ssv:Parameters>", "  <ssv:Units>",
              '    <ssc:Unit name="rad/s"><ssc:BaseUnit s="-1" rad="1"/></ssc:Unit>',
              '    <ssc:Unit name="s"><ssc:BaseUnit s="1"/></ssc:Unit>',
              "  </ssv:Units>", "</ssv:ParameterSet>", ""]
    with open(path, "w") as fh:
        fh.write("\n".join(lines))


if __name__ == "__main__":
    import sys

    from ..parameters import load_parameter_set, project_ssp_dir

    target = sys.argv[1] if len(sys.argv) > 1 else project_ssp_dir() / "gains.ssv"
    write_gains_ssv(target, shipped_gains(RobotModel(load_parameter_set("robot"))))
    print(f"wrote {target}")
