"""``nlc-kf``: the nonlinear law of nlc-mdob on a Kalman filter whose model holds the disturbance.

nlc-mdob (controllers.py) estimates the disturbance from the momentum balance
of the velocities it is given; on the sensors those are themselves estimates
of a filter that does not know of any EE force, so the load is seen late and
twice filtered. ``nlc-kf`` replaces both by one filter
(:class:`DisturbanceFilter`): the state estimator of control/estimators.py
(the nonlinear model as predictor, a constant gain) augmented with the
disturbance model of control/disturbance_model.py, a force on each cart and
a modal force on the elastic coordinates (random walks), and the EE force's
sine as a vector at the EE (an oscillator at the load's frequency):

    z = [x, d, e, s, s'/omega]
    z_k^- = [Phi(x; u + d, e, s), d, e, R(omega h) [s, s'/omega]]   one RK4 step of the plant model
    z_k = z_k^- + K (y_k - C x_k^-)                                  K: disturbance_model.filter_gain

The estimate enters nlc-mdob's law as its observer's does: as a known force
in eq. (5) (d, the modal load low-passed with ``kf_load_tau``, the sine's
generalized force), and the modal load, low-passed, in the desired
configuration re-solved so that the deflected link keeps the EE on the path.
The per-sample correction is one kernel call (``lr_kf_correct``,
kernel/disturbance_filter.c); the prediction is the plant's kernel stepper;
the law is nlc-mdob's kernel calls (lr_load_reference, lr_nlc_law).
docs/control.md §8 derives it.
"""
from __future__ import annotations

import numpy as np

from ...cosim.errors import UserError
from ..model.native import address
from ..model.plant import Plant, equilibrium_state
from .controllers import NlcMomentumObserver
from .design import DESIGN
from .disturbance_model import filter_gain, gauges_of, oscillator, sensor_noise, weights_from
from .estimators import measurement_matrix


class DisturbanceFilter:
    """q, q' and the disturbance [d (2), e (n), s (2), s'/omega (2)] from the sensor channels.

    ``coordinate_map(q)`` gives T = dq/dp at q (nlc-mdob's observer has it).
    """

    def __init__(self, model, h: float, params: dict, pose, coordinate_map):
        self.model, self.h = model, h
        weights = weights_from(params)
        self.gauges = gauges_of(model, params)
        C = measurement_matrix(model, self.gauges)
        R = sensor_noise(params, weights["gauge_noise"])
        x0 = equilibrium_state(model, *pose)
        self._coordinate_map = coordinate_map
        K, _ = filter_gain(model, h, x0, coordinate_map(model.expand(x0)[0]).copy(), C, R, weights)
        n = model.n
        self.nx = nx = 2 * (2 + n)
        self.nz = nz = K.shape[0]
        # [nz, ny, nx, C (ny x nx), K (nz x ny)] for the kernel's correction
        self.block = np.ascontiguousarray(np.concatenate([[nz, 6, nx], C.ravel(), K.ravel()]))
        self._sine = oscillator(weights["omega"], h)
        self._gauge_inverse = np.linalg.pinv(self.gauges)
        self._plant = Plant(model, x0, internal_step=h)
        self.z = np.zeros(nz)
        self.y = np.zeros(6)
        self._lib = model._lib
        self._addresses = (address(self.block), address(self.y), address(self.z))
        self.started = False
        self.map = self.ee_and_map(model.expand(x0)[0])  # (J T)^T at the last estimate

    @property
    def disturbance(self) -> np.ndarray:
        """[d (2) [N], e (n), s (2) [N], s'/omega (2) [N]]: a view of the estimate."""
        return self.z[self.nx:]

    def ee_and_map(self, q):
        """(J T)^T (m x 2) at q: the independent coordinates' generalized force per EE force."""
        _, J, _ = self.model.ee(q)
        return (J @ self._coordinate_map(q)).T

    def applied(self, u) -> tuple[tuple[float, float], tuple[float, float]]:
        """The cart forces and the EE force that apply u, d, e and the sine to the model.

        The plant takes forces on the carts and at the EE only: the modal force e
        is applied by the EE force of least norm that has it as its modal part,
        its cart part taken off the carts' forces. The map is the last estimate's
        (:attr:`map`, one sample old: it varies with the pose, slowly).
        """
        n, w, JTt = self.model.n, self.disturbance, self.map
        A = JTt[2:]  # n x 2: modal force per EE force
        f = A.T @ np.linalg.solve(A @ A.T, w[2:2 + n]) + w[2 + n:4 + n]
        F = u + w[:2] - JTt[:2] @ (f - w[2 + n:4 + n])
        return (F[0], F[1]), (f[0], f[1])

    def estimate(self, y, u_last) -> tuple[np.ndarray, np.ndarray]:
        """q, q' at this sample from its reading y; u_last the drive force applied over the last sample."""
        nx, m = self.nx, 2 + self.model.n
        self.y[:] = y
        z = self.z
        if not self.started:
            z[:] = 0.0
            z[:2], z[m:m + 2] = self.y[:2], self.y[2:4]
            z[2:m] = self._gauge_inverse @ self.y[4:]
            self.started = True
        else:
            plant, w = self._plant, self.disturbance
            plant.x[:] = z[:nx]
            F, f = self.applied(np.asarray(u_last, float))
            plant.advance(self.h, F, f)
            z[:nx] = plant.x
            w[-4:] = self._sine @ w[-4:]
            if self._lib.lr_kf_correct(*self._addresses):
                raise UserError("controller: the nlc-kf filter does not fit the kernel's sizes")
        q, qd = self.model.expand(z[:nx])
        self.map = self.ee_and_map(q)
        return q, qd

    def get_state(self) -> dict:
        return {"z": self.z.copy(), "started": self.started, "map": self.map.copy()}

    def set_state(self, state: dict) -> None:
        self.z[:] = state["z"]
        self.started = bool(state["started"])
        self.map[:] = state["map"]


class NlcKalman(NlcMomentumObserver):
    """nlc-mdob's law on :class:`DisturbanceFilter`'s estimate; see the module docstring."""

    kind = "nlc-kf"

    def __init__(self, model, traj, params, **kwargs):
        super().__init__(model, traj, {**params, "load_tau": params["kf_load_tau"]}, **kwargs)
        self.estimator = None  # the filter below reads the sensors
        observer = self.observer  # nlc-mdob's: only its force buffer and coordinate map serve here

        def coordinate_map(q):
            return observer.coordinate_map(model.constraint(q)[1])

        self.filter = DisturbanceFilter(model, self.h, params, DESIGN["pose"], coordinate_map)
        self._select = np.r_[0, 1, 4:model.nq]
        self._force = observer.force  # the law's known force, full coordinates
        self._load_estimate = np.zeros(2 + model.n)  # what the desired configuration is re-solved for
        self._load_estimate_address = address(self._load_estimate)

    def sample(self, t, y=None, q=None, qd=None):
        if self.measurement == "ideal":
            if q is None or qd is None:
                raise UserError("controller: measurement 'ideal' needs the plant's coordinates")
            eps = self.filter.gauges @ np.asarray(q[4:], float)
            y = (q[0], q[1], qd[0], qd[1], *eps)
        elif y is None:
            raise UserError("controller: measurement 'sensors' needs the sensor reading")
        q_hat, qd_hat = self.filter.estimate(y, self.u)
        return self.update(t, q_hat, qd_hat)

    def update(self, t, q, qd):
        k = int(round(t / self.h))
        n, w = self.model.n, self.filter.disturbance
        # the reference is re-solved for the modal load (low-passed in the kernel, kf_load_tau)
        self._load_estimate[2:] = w[2:2 + n]
        ref = self._buffers.load_reference(self._reference_address(t, k), self._path(t, k), self._load_address,
                                           self._load_estimate_address)
        # the law's known force: d, the modal load as low-passed, the sine as estimated
        known = self.d_load.copy()
        known[:2] += w[:2]
        known += self.filter.map @ w[2 + n:4 + n]
        self._force[self._select] = known
        u1, u2 = self._buffers.nlc_law(q, qd, ref, self._gains_address, Q_address=self.observer.force_address)[:2]
        h1, h2 = self._hold(k)
        self.u = self.limit(u1 + h1, u2 + h2)
        self.d_hat = w[:2].copy()
        return self.u

    def estimated_ee_force(self, q) -> np.ndarray:
        """The EE force that would explain the estimate's load and sine (least squares, friction aside)."""
        n, w = self.model.n, self.filter.disturbance
        A = self.filter.ee_and_map(q)[2:]
        return A.T @ np.linalg.solve(A @ A.T, w[2:2 + n]) + w[2 + n:4 + n]

    def get_state(self):
        return {"u": self.u.copy(), "d_hat": self.d_hat.copy(), "d_load": self.d_load.copy(),
                "filter": self.filter.get_state()}

    def set_state(self, state):
        self.u = np.array(state["u"], float)
        self.d_hat = np.array(state["d_hat"], float)
        self.d_load[:] = state["d_load"]
        self.filter.set_state(state["filter"])
