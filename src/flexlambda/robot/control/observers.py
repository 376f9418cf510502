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
  every sample, L = h / tau. The compiled kernel takes its two steps per
  sample (the correction and the commit of the sample, about a microsecond
  each in C against some fifty numpy operations); the class docstring states
  them in numpy, as tests/robot/control/test_control_kernel.py checks them.

Inside a controller both observers' arrays are views of the kernel
controller block's state (kernel/controller_block.c runs them at each
sample); on their own they keep arrays of their own.
"""
from __future__ import annotations

import numpy as np

from ..model.native import address
from ..model.robot import DynamicsBuffers, RobotModel


def coordinate_map(C: np.ndarray, T: np.ndarray | None = None, select: np.ndarray | None = None) -> np.ndarray:
    """T = dq/dp (nq x (2 + n)) from the constraint Jacobian C(q): the angles follow the carts.

    C T = 0 with T's rows of s and qe the identity gives
    T_alpha = -C_alpha^-1 C[:, (s, qe)]. ``T``, if given, is written in place
    (its rows of s and qe already the identity), as ``select`` = [0, 1, 4, ..] (the
    rows of p in q) can be: a sample's call allocates nothing.
    """
    nq = C.shape[1]
    if select is None:
        select = np.r_[0, 1, 4:nq]
    if T is None:
        T = np.zeros((nq, len(select)))
        T[select, np.arange(len(select))] = 1.0
    (a, b), (c, d) = C[:, 2:4].tolist()
    Cs = C[:, select]
    # -C_alpha^-1 Cs by Cramer's rule, C_alpha = [[a, b], [c, d]]
    det = a * d - b * c
    T[2] = (b * Cs[1] - d * Cs[0]) / det
    T[3] = (c * Cs[0] - a * Cs[1]) / det
    return T


def coordinate_map_at(model, q: np.ndarray) -> np.ndarray:
    """T = dq/dp at the configuration q of ``model`` (a new array)."""
    return coordinate_map(model.constraint(q)[1])


class PaperObserver:
    """Eq. (15), sampled. The nlc-dob controller advances it in the kernel
    (lr_nlc_dob_law), which reads and updates :attr:`block` in place."""

    def __init__(self, H: np.ndarray, P: np.ndarray, h: float, block: np.ndarray | None = None):
        self.gain_matrix = np.linalg.inv(H)  # H^-1
        self.P = np.asarray(P, float)
        self.h = h
        # [h H^-1 (4), P (4), d_hat (2)], row-major, as the kernel takes them; ``block`` is
        # the controller block's (its kernel set the constants up), else one of our own
        if block is None:
            block = np.concatenate([(h * self.gain_matrix).ravel(), self.P.ravel(), np.zeros(2)])
        self.block = block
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

    With p' the measured independent velocities at this sample, a0 and a1 the
    model's p'' at the last and at this sample (d_hat and the drive force held
    over the sample applied), T = dq/dp (:meth:`coordinate_map`) and M = M(q):

        predicted = p0' + h / 2 (a0 + a1)
        d_hat += L / h T^T M T (p' - predicted)

    The kernel takes both steps (lr_momentum_correct, lr_momentum_commit) on
    :attr:`block` = [h, L, u (2), [q, q'] at the last sample (2 nq), a0 (2 + n),
    d_hat (2 + n), the full-coordinate force of d_hat (nq)], in place.
    """

    def __init__(self, model: RobotModel, h: float, tau: float, block: np.ndarray | None = None,
                 has_last: np.ndarray | None = None):
        if not tau >= h:
            raise ValueError("the observer time constant must be at least one sample")
        self.model = model
        self.h = h
        self.L = h / tau
        nq, m = model.nq, 2 + model.n
        self.m = m
        # ``block`` and ``has_last`` (an int32 (1,)) are a controller block's state, else our own
        self.block = np.zeros(4 + 2 * nq + 2 * m + nq) if block is None else block
        self._last = np.zeros(1, np.int32) if has_last is None else has_last
        self.block[:2] = h, self.L
        self.address = address(self.block)
        self._u = self.block[2:4]
        self._x0 = self.block[4:4 + 2 * nq]
        self._a0 = self.block[4 + 2 * nq:4 + 2 * nq + m]
        self.estimate = self.block[4 + 2 * nq + m:4 + 2 * nq + 2 * m]  # d_hat, overwritten in place
        self.force = self.block[4 + 2 * nq + 2 * m:]  # generalized_force(d_hat)
        self.estimate_address = address(self.estimate)
        self.force_address = address(self.force)
        self._buffers = DynamicsBuffers(model)
        self._select = np.r_[0, 1, 4:nq]  # full -> independent coordinates
        self._T = np.zeros((nq, m))
        self._T[self._select, np.arange(m)] = 1.0

    @property
    def d_hat(self) -> np.ndarray:
        return self.estimate.copy()

    @property
    def _has_last(self) -> bool:
        """Committed a sample since the start (or the state set)."""
        return bool(self._last[0])

    @_has_last.setter
    def _has_last(self, value: bool) -> None:
        self._last[0] = int(value)

    def generalized_force(self, d: np.ndarray) -> np.ndarray:
        """Full-coordinate applied force whose independent projection is d."""
        Q = np.zeros(self.model.nq)
        Q[self._select] = d
        return Q

    def update(self, q: np.ndarray, qd: np.ndarray, u_applied_last: np.ndarray | None) -> np.ndarray:
        """Correct the estimate with the measurement (q, qd) at this sample.

        ``u_applied_last`` is the drive force held over the sample that just
        ended; the estimate is not moved before a sample was committed.
        """
        if self._has_last and u_applied_last is not None:
            self._u[:] = u_applied_last
            self._buffers.momentum_correct(q, qd, self.address)
        return self.estimate

    def coordinate_map(self, C: np.ndarray) -> np.ndarray:
        """T = dq/dp from the constraint Jacobian C(q) (:func:`coordinate_map`), in a buffer of ours."""
        return coordinate_map(C, self._T, self._select)

    def commit(self, q: np.ndarray, qd: np.ndarray, u: np.ndarray) -> None:
        """Remember this sample's state and the drive force now applied."""
        self._u[:] = u
        self._buffers.momentum_commit(q, qd, self.address)
        self._has_last = True

    def get_state(self) -> dict:
        state = {"d_hat": self.d_hat}
        if self._has_last:
            nq = self.model.nq
            state["last_q"], state["last_qd"] = self._x0[:nq].copy(), self._x0[nq:].copy()
            state["last_a"] = self._a0.copy()
        return state

    def set_state(self, state: dict) -> None:
        self.estimate[:] = state["d_hat"]
        self.force[:] = self.generalized_force(self.estimate)
        self._has_last = "last_q" in state
        if self._has_last:
            self._x0[:] = np.r_[state["last_q"], state["last_qd"]]
            self._a0[:] = state["last_a"]
