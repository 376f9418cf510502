"""Disturbance observers, sampled (forward in time at each controller sample).

- :class:`PaperObserver`: eq. (15) of the paper, d_hat_a' = H^-1 M_a^-T P e_a'.
  It integrates the actuated velocity error, so d_hat_a follows the actuated
  position error: extra stiffness, no integral action; and it sees only what
  moves the drives.
- :class:`MomentumObserver`: our estimate of the disturbance on every
  independent coordinate p = [s1, s2, qe] (the elastic ones included), with
  exponential convergence: the generalized momentum M_r p' predicted by the
  model over one sample (trapezoidal, with the last estimate in the model) is
  compared with the measured one, and the estimate moves by a fixed fraction
  of the mismatch. For a constant disturbance the error shrinks by (1 - L)
  every sample, L = h / tau.
"""
from __future__ import annotations

import numpy as np

from ..model.native import address
from ..model.robot import DynamicsBuffers, RobotModel


class PaperObserver:
    """Eq. (15), sampled. The nlc-dob controller advances it in the kernel
    (lr_nlc_dob_law), which reads and updates :attr:`block` in place."""

    def __init__(self, H: np.ndarray, P: np.ndarray, h: float):
        self.gain_matrix = np.linalg.inv(H)  # H^-1
        self.P = np.asarray(P, float)
        self.h = h
        # [h H^-1 (4), P (4), d_hat (2)], row-major, as the kernel takes them
        self.block = np.concatenate([(h * self.gain_matrix).ravel(), self.P.ravel(), np.zeros(2)])
        self.address = address(self.block)

    @property
    def d_hat(self) -> np.ndarray:
        return self.block[8:].copy()

    def update(self, M: np.ndarray, ed_a: np.ndarray) -> np.ndarray:
        """One sample of eq. (15) with the actuated block M_a of M(q) and e_a'."""
        rate = self.gain_matrix @ np.linalg.solve(M[:2, :2].T, self.P @ ed_a)
        self.block[8:] += self.h * rate
        return self.d_hat

    def get_state(self) -> dict:
        return {"d_hat": self.d_hat}

    def set_state(self, state: dict) -> None:
        self.block[8:] = state["d_hat"]


class MomentumObserver:
    """Disturbance on the independent coordinates, from the momentum balance.

    ``d_hat`` has 2 + n entries: forces on the two carts [N] and modal forces
    on the elastic coordinates, in the units of the equations of motion.
    """

    def __init__(self, model: RobotModel, h: float, tau: float):
        if not tau >= h:
            raise ValueError("the observer time constant must be at least one sample")
        self.model = model
        self.h = h
        self.L = h / tau
        self.m = 2 + model.n
        self.d_hat = np.zeros(self.m)
        self._buffers = DynamicsBuffers(model)
        self._last = None  # (q, qd, predicted acceleration) at the previous sample
        self._select = np.r_[0, 1, 4:model.nq]  # full -> independent coordinates
        self._T = np.zeros((model.nq, self.m))
        self._T[self._select, np.arange(self.m)] = 1.0

    def generalized_force(self, d: np.ndarray) -> np.ndarray:
        """Full-coordinate applied force whose independent projection is d."""
        Q = np.zeros(self.model.nq)
        Q[self._select] = d
        return Q

    def _acceleration(self, q, qd, u):
        Q = self.generalized_force(self.d_hat)
        Q[:2] += u
        return self._buffers.accel(q, qd, Q)[self._select].copy()

    def update(self, q: np.ndarray, qd: np.ndarray, u_applied_last: np.ndarray | None,
               M: np.ndarray, C: np.ndarray) -> np.ndarray:
        """Correct the estimate with the measurement (q, qd) at this sample.

        ``u_applied_last`` is the drive force held over the sample that just
        ended; M = M(q) and C = C(q) are the caller's, evaluated at q.
        """
        if self._last is not None and u_applied_last is not None:
            _, qd0, a0 = self._last
            a1 = self._acceleration(q, qd, u_applied_last)
            predicted = qd0[self._select] + 0.5 * self.h * (a0 + a1)
            mismatch = qd[self._select] - predicted
            T = self.coordinate_map(C)
            # momentum mismatch over the sample (M_r = T^T M T) -> the force the model missed
            self.d_hat = self.d_hat + self.L * (T.T @ (M @ (T @ mismatch))) / self.h
        return self.d_hat

    def coordinate_map(self, C: np.ndarray) -> np.ndarray:
        """T = dq/dp from the constraint Jacobian C(q): the angles follow the carts.

        C T = 0 with T's rows of s and qe the identity gives
        T_alpha = -C_alpha^-1 C[:, (s, qe)].
        """
        T = self._T
        (a, b), (c, d) = C[:, 2:4].tolist()
        Cs = C[:, self._select]
        # -C_alpha^-1 Cs by Cramer's rule, C_alpha = [[a, b], [c, d]]
        det = a * d - b * c
        T[2] = (b * Cs[1] - d * Cs[0]) / det
        T[3] = (c * Cs[0] - a * Cs[1]) / det
        return T

    def commit(self, q: np.ndarray, qd: np.ndarray, u: np.ndarray) -> None:
        """Remember this sample's state and the drive force now applied."""
        self._last = (q.copy(), qd.copy(), self._acceleration(q, qd, u))

    def get_state(self) -> dict:
        state = {"d_hat": self.d_hat.copy()}
        if self._last is not None:
            state["last_q"], state["last_qd"], state["last_a"] = (a.copy() for a in self._last)
        return state

    def set_state(self, state: dict) -> None:
        self.d_hat = np.array(state["d_hat"], float)
        if "last_q" in state:
            self._last = (np.array(state["last_q"]), np.array(state["last_qd"]), np.array(state["last_a"]))
        else:
            self._last = None
