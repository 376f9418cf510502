"""The plant: the robot's dynamics advanced over a step with its inputs held.

This is what the LambdaRobot FMU, the monolithic reference and the hardware
stand-in step. The state is the independent set x = [s1, s2, qe, s1', s2',
qe']; the angles follow from the loop closure in closed form, so the
constraint holds to round-off however long the run (no drift to stabilize).
Inside a step the compiled kernel takes fixed classical Runge-Kutta substeps:
deterministic (a replay after a state rollback is bit-identical) and, for the
robot's low modal frequencies, accurate far beyond what tracking needs (see
bench/bench_model.py for the error against a tight adaptive reference).
"""
from __future__ import annotations

import math

import numpy as np

from . import native
from .robot import RobotModel


def equilibrium_state(model: RobotModel, x_ee: float, y_ee: float) -> np.ndarray:
    """At rest in static equilibrium with the EE at (x_ee, y_ee), the drives holding.

    With no in-plane gravity the strip is straight (qe = 0); otherwise the
    elastic coordinates balance the weight of the link.
    """
    zeros = np.zeros(model.n)

    def elastic_residual(qe):
        q, _, qdd, _ = model.servo(qe, zeros, [x_ee, y_ee], [0.0, 0.0], [0.0, 0.0])
        return qdd[4:]

    qe = zeros
    if model.params["g_y"] != 0.0:
        from scipy.optimize import fsolve  # here: only a robot under in-plane gravity needs it

        qe = fsolve(elastic_residual, zeros, xtol=1e-14)
    q, qd, _, _ = model.servo(qe, zeros, [x_ee, y_ee], [0.0, 0.0], [0.0, 0.0])
    return model.state_from(q, np.zeros(model.nq))


def start_state(model: RobotModel, params) -> np.ndarray:
    """Where every run starts: at rest in equilibrium with the EE at the parameters' x_ee_start, y_ee_start."""
    return equilibrium_state(model, float(params["x_ee_start"]), float(params["y_ee_start"]))


def one_mode_coordinates(model: RobotModel, q, qd) -> tuple[np.ndarray, np.ndarray]:
    """q, q' of the plant as a one-mode model reads them: the elastic coordinate is
    the tip (EE) deflection sum_i phi_i(L1) qe_i, its rate the rate of that sum.

    The rigid coordinates are exact whatever the plant's modes (the chord frame
    passes through the mid joint, where every mode vanishes), and with the tip
    deflection the one-mode model's EE position is the plant's EE position: what
    an EE-tracking law needs to see. A one-mode plant's own coordinates pass unchanged.
    """
    if model.n == 1:
        return np.asarray(q, float), np.asarray(qd, float)
    phi = model.link.phi_tip
    return (np.concatenate([q[:4], [phi @ q[4:]]]), np.concatenate([qd[:4], [phi @ qd[4:]]]))


def holding_forces(model: RobotModel, x: np.ndarray) -> np.ndarray:
    """Drive forces that keep the state x at rest (zero unless gravity acts)."""
    q, qd = model.expand(x)
    _, _, _, u = model.servo(q[4:], qd[4:], model.ee(q)[0], [0.0, 0.0], [0.0, 0.0])
    return u


class Plant:
    """The robot advanced step by step with held inputs.

    Parameters
    ----------
    model : RobotModel
    x0 : initial independent state
    internal_step : the largest Runge-Kutta substep [s]; a step of h takes
        ceil(h / internal_step) equal substeps.

    After every step ``q``, ``qd``, ``r_ee`` and ``strain`` hold the outputs;
    ``outputs`` is all of them in that order, one array (the first three are
    views of it); :meth:`one_mode_outputs` the same in a one-mode model's
    coordinates (:func:`one_mode_coordinates`), what the plant FMU reports.
    """

    def __init__(self, model: RobotModel, x0, internal_step: float = 2.5e-4):
        if not internal_step > 0:
            raise ValueError("internal_step must be positive")
        self.model = model
        self._internal_step = float(internal_step)
        self._substeps = (None, 1)  # (h, substeps for h): a host steps with one h, at every step
        self.x = np.array(x0, float)
        self.time = 0.0
        self._F = np.zeros(2)
        self._fee = np.zeros(2)
        nq = model.nq
        # q, q', r_ee and the strain are views of one buffer, so a host copies them out at once.
        self.outputs = np.zeros(2 * nq + 3)
        self.q, self.qd = self.outputs[:nq], self.outputs[nq:2 * nq]
        self.r_ee, self._strain = self.outputs[2 * nq:2 * nq + 2], self.outputs[2 * nq + 2:]
        a = native.address
        self._step_fn = model._lib.lr_plant_step
        self._step_args = (model._pa, a(self.x), a(self._F), a(self._fee))
        self._out_fn = model._lib.lr_plant_outputs
        self._out_args = (model._pa, a(self.x), a(self.q), a(self.qd), a(self.r_ee), a(self._strain))
        self.update_outputs()

    def advance(self, h: float, F_cart, f_ee=(0.0, 0.0)) -> None:
        """Advance by h with the cart forces (drive + friction) and the EE force held."""
        # Element-wise: a third of the time of a slice assignment from a tuple, at every step.
        self._F[0], self._F[1] = F_cart
        self._fee[0], self._fee[1] = f_ee
        if self._step_fn(*self._step_args, float(h), self.substeps(h)):
            raise RuntimeError(f"the mechanism cannot close at t = {self.time + h:.6g} s")
        self.time += h
        if self._out_fn(*self._out_args):  # update_outputs, inlined: it runs at every step
            raise RuntimeError("the mechanism cannot close")

    def substeps(self, h: float) -> int:
        """The Runge-Kutta substeps of a step of h: ceil(h / internal_step), at least one."""
        last_h, nsub = self._substeps
        if h != last_h:
            nsub = max(1, math.ceil(h / self._internal_step - 1e-9))
            self._substeps = (h, nsub)
        return nsub

    @property
    def kernel_buffers(self) -> tuple[int, ...]:
        """The addresses of the model's parameters, the state and the outputs q, q', r_ee, strain, as the
        kernel's lr_plant_outputs takes them (model/coupled.py steps the plant in the kernel)."""
        return self._out_args

    @property
    def internal_step(self) -> float:
        """The largest substep, fixed at construction (a new one needs a new Plant)."""
        return self._internal_step

    def update_outputs(self) -> None:
        if self._out_fn(*self._out_args):
            raise RuntimeError("the mechanism cannot close")

    def one_mode_outputs(self) -> list[float]:
        """q, q' as :func:`one_mode_coordinates` gives them, then r_ee and the strain (of every mode)."""
        if self.model.n == 1:  # the plant's own coordinates: the list at once, at every step
            return self.outputs.tolist()
        q, qd = one_mode_coordinates(self.model, self.q, self.qd)
        return q.tolist() + qd.tolist() + self.outputs[2 * self.model.nq:].tolist()

    @property
    def strain(self) -> float:
        return float(self._strain[0])

    def get_state(self) -> tuple:
        return self.x.copy(), self.time

    def set_state(self, state) -> None:
        x, t = state
        self.x[:] = x
        self.time = float(t)
        self.update_outputs()
