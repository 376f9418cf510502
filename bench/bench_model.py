"""Cost of the robot model: one evaluation of the dynamics and the plant alone.

    python bench/bench_model.py

1. One evaluation of eq. (4) and the solve for q'': M, f, B_u
   (DynamicsBuffers.reduced) plus q'' under the drive forces
   (DynamicsBuffers.accel), against the same computation written in plain
   numpy from the same closed forms.
2. The plant alone over 0.9 s with given inputs held over 1 ms
   (Plant.advance), for several internal Runge-Kutta steps: wall time,
   real-time factor and the max EE error against simulate_adaptive(hold=1e-3).
   Targets: <= 10 us per evaluation, >= 50x real time at 1e-7 m.
"""
from __future__ import annotations

import time

import numpy as np

from flexlambda.robot.control.feedforward import flexible_feedforward
from flexlambda.robot.control.trajectory import Trajectory, TrajectoryParameters
from flexlambda.robot.model.plant import Plant, equilibrium_state
from flexlambda.robot.model.robot import DynamicsBuffers, RobotModel
from flexlambda.robot.model.simulate import simulate_adaptive
from flexlambda.robot.parameters import load_parameter_set


def paper_trajectory(model):
    """The task of the parameter sets: from the robot's start point (robot.ssv) to the controller's end."""
    return Trajectory(TrajectoryParameters.from_mapping({**model.params, **load_parameter_set("controller")}))


T_RUN = 0.9
H = 1e-3


def best_time(fn, repeat: int = 5, number: int = 1) -> float:
    """Best wall time of ``number`` calls, over ``repeat`` tries [s per call]."""
    best = np.inf
    for _ in range(repeat):
        start = time.perf_counter()
        for _ in range(number):
            fn()
        best = min(best, (time.perf_counter() - start) / number)
    return best


class NumpyDynamics:
    """The kernel's closed forms (docs/model.md) in plain numpy: the comparison."""

    def __init__(self, model: RobotModel):
        prm, link = model.params, model.link
        self.n, self.nq = model.n, model.nq
        self.mc1, self.mc2 = prm["m_cart1"], prm["m_cart2"]
        self.a, self.L2, self.m2 = prm["xi_mid"], prm["L2"], prm["m_short"]
        self.J2 = self.m2 * self.L2**2 / 3
        self.link = link

    def mass_force(self, q, qd):
        link, nq = self.link, self.nq
        ca, sa, c2, s2 = np.cos(q[2]), np.sin(q[2]), np.cos(q[3]), np.sin(q[3])
        qe, qed = q[4:], qd[4:]
        S1q, S1qd = link.S1 @ qe, link.S1 @ qed
        Mq = link.Mee @ qe
        M = np.zeros((nq, nq))
        M[0, 0] = self.mc1 + link.mass
        M[0, 2] = M[2, 0] = -(link.c0 * sa + S1q * ca)
        M[1, 1] = self.mc2 + self.m2
        M[1, 3] = M[3, 1] = -0.5 * self.m2 * self.L2 * s2
        M[2, 2] = link.I0 + qe @ Mq
        M[3, 3] = self.J2
        M[0, 4:] = M[4:, 0] = -sa * link.S1
        M[2, 4:] = M[4:, 2] = link.S2
        M[4:, 4:] = link.Mee
        ad = qd[2]
        fp = np.zeros(nq)
        fp[0] = ad**2 * (link.c0 * ca - S1q * sa) + 2 * ad * ca * S1qd
        fp[1] = 0.5 * self.m2 * self.L2 * c2 * qd[3]**2
        fp[2] = -2 * ad * (qed @ Mq)
        fp[4:] = ad**2 * Mq - link.Kee @ qe - link.Dee @ qed
        return M, fp

    def constraint(self, q, qd):
        a, L2 = self.a, self.L2
        c1, s1, c2, s2 = np.cos(q[2]), np.sin(q[2]), np.cos(q[3]), np.sin(q[3])
        C = np.zeros((2, self.nq))
        C[0, :4] = [1.0, -1.0, -a * s1, L2 * s2]
        C[1, 2:4] = [a * c1, -L2 * c2]
        gamma = np.array([a * c1 * qd[2]**2 - L2 * c2 * qd[3]**2, a * s1 * qd[2]**2 - L2 * s2 * qd[3]**2])
        return C, gamma

    def reduced_and_accel(self, q, qd, u):
        """M, f, B_u of eq. (4) and q'' = M^-1 (f + B_u u)."""
        M, fp = self.mass_force(q, qd)
        C, gamma = self.constraint(q, qd)
        B = np.zeros((self.nq, 2))
        B[0, 0] = B[1, 1] = 1.0
        X = np.linalg.solve(M, np.column_stack([fp, C.T, B]))
        W = C @ X[:, 1:3]
        lam_q = np.linalg.solve(W, gamma - C @ X[:, 0])
        lam_u = -np.linalg.solve(W, C @ X[:, 3:])
        f = fp + C.T @ lam_q
        Bu = B + C.T @ lam_u
        qdd = np.linalg.solve(M, f + Bu @ u)
        return M, f, Bu, qdd


def bench_evaluation(model: RobotModel) -> None:
    x = equilibrium_state(model, -0.7, -0.4)
    x[2] = 5e-3
    x[3:] = [0.3, -0.2, 0.1]
    q, qd = model.expand(x)
    u = np.array([12.0, -7.0])
    Q = np.zeros(model.nq)
    Q[:2] = u
    buffers = DynamicsBuffers(model)

    def compiled():
        buffers.reduced(q, qd)
        buffers.accel(q, qd, Q)

    plain = NumpyDynamics(model)
    M_np, f_np, Bu_np, qdd_np = plain.reduced_and_accel(q, qd, u)
    M, f, Bu = (a.copy() for a in buffers.reduced(q, qd))
    qdd = buffers.accel(q, qd, Q).copy()
    agree = max(np.abs(M_np - M).max(), np.abs(f_np - f).max(), np.abs(Bu_np - Bu).max(), np.abs(qdd_np - qdd).max())
    t_c = best_time(compiled, repeat=7, number=20000)
    t_np = best_time(lambda: plain.reduced_and_accel(q, qd, u), repeat=5, number=2000)
    print(f"one evaluation of M, f, B_u and q'' (n = {model.n}):")
    print(f"  compiled kernel (DynamicsBuffers.reduced + accel)  {1e6 * t_c:8.2f} us   target <= 10 us")
    print(f"  plain numpy, same closed forms                     {1e6 * t_np:8.2f} us   ({t_np / t_c:.0f}x slower)")
    print(f"  largest difference between the two                 {agree:.1e}")


def bench_plant(model: RobotModel) -> None:
    trajectory = paper_trajectory(model)
    x0 = equilibrium_state(model, *trajectory.start)
    steps = int(round(T_RUN / H))
    inputs = {
        "flexible feedforward": flexible_feedforward(model, trajectory, T_RUN).hold_means(H),
        "+-50 N at 5 Hz": np.array([[50 * np.cos(2 * np.pi * 5 * t), -50 * np.cos(2 * np.pi * 5 * t + 0.5)]
                                    for t in np.arange(steps) * H]),
    }
    print(f"\nthe plant alone over {T_RUN} s, inputs held over {1e3 * H:g} ms (Plant.advance):")
    print(f"  {'inputs':<22} {'internal step':>13} {'wall [ms]':>10} {'x real time':>12} {'max EE error [m]':>17}")
    for name, u in inputs.items():
        reference = simulate_adaptive(model, x0, T_RUN, lambda t, q, qd: (u[min(int(round(t / H)), steps - 1)],
                                                                         (0.0, 0.0)), hold=H).r_ee
        for internal in (1e-3, 5e-4, 2.5e-4):
            plant = Plant(model, x0, internal)
            ee = np.empty((steps + 1, 2))

            def run():
                plant.set_state((x0, 0.0))
                ee[0] = plant.r_ee
                for k in range(steps):
                    plant.advance(H, u[k])
                    ee[k + 1] = plant.r_ee

            wall = best_time(run, repeat=5)
            error = np.abs(ee - reference).max()
            print(f"  {name:<22} {internal:>13.2e} {1e3 * wall:>10.2f} {T_RUN / wall:>12.0f} {error:>17.2e}")
    print("  targets: >= 50x real time at <= 1e-7 m")


def main() -> None:
    model = RobotModel(load_parameter_set("robot"))
    bench_evaluation(model)
    bench_plant(model)


if __name__ == "__main__":
    main()
