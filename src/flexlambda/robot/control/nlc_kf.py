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

With a measurement delay of d samples (sensors.ssv's ``measurement_delay``, on the
sensors) y_k is the state at t_k - d h: the filter corrects its estimate at that
instant and predicts it to t_k through the d forces applied since, as the state
estimator does (lr_kf_set_delay).

The estimate enters nlc-mdob's law as its observer's does: as a known force
in eq. (5) (d, the modal load low-passed with ``kf_load_tau``, the sine's
generalized force), and the modal load, low-passed, in the desired
configuration re-solved so that the deflected link keeps the EE on the path.

Where it is computed: a sample is one call of the kernel's controller block,
kind LR_KIND_NLC_KF (kernel/controller_block.c: the filter's step of
kernel/disturbance_filter.c, then the law); the design (K, the oscillator,
the map at the design pose) is Python and travels in the blob (``kf_*``
sections). The filter alone is the same C step on a state of its own.
docs/control.md §8 derives it.
"""
from __future__ import annotations

import ctypes

import numpy as np

from ...cosim.errors import UserError
from ..model import native
from ..model.block_structs import DELAY_MAX, KfState, state_view
from ..model.native import address
from ..model.plant import equilibrium_state
from ..model.sensors import SensorParameters
from .controllers import NlcMomentumObserver
from .design import DESIGN
from .disturbance_model import filter_gain, oscillator, weights_from
from .estimators import delay_samples, measurement_matrix, sensor_noise
from .observers import coordinate_map_at


class DisturbanceFilter:
    """q, q' and the disturbance [d (2), e (n), s (2), s'/omega (2)] from the sensor channels.

    The per-sample step is the kernel's
    (lr_kf_estimate); :attr:`z` and :attr:`map` are views of its state, the
    controller block's once :meth:`bind` is given its filter.

    ``rest_load_drift`` [N/s], if given, designs a second gain :attr:`K_rest` for a
    slower modal load, which the correction blends into at rest (nlc-kf on the
    sensors: with more modes than it models its modal load must be slow there,
    docs/control.md §8).
    """

    def __init__(self, model, h: float, params: dict, pose, rest_load_drift: float | None = None):
        self.model, self.h = model, h
        weights = weights_from(params)
        sensors = SensorParameters.from_mapping(params)
        self.gauges = sensors.gauges(model)
        # the readings' delay: on the sensors, as the state estimator takes it; the exact channels have none
        self.delay_samples = delay_samples(sensors, h, params) if str(params["measurement"]) == "sensors" else 0
        C = measurement_matrix(model, self.gauges)
        R = sensor_noise(sensors, weights["gauge_noise"])
        x0 = equilibrium_state(model, *pose)
        T0 = coordinate_map_at(model, model.expand(x0)[0])
        K, _ = filter_gain(model, h, x0, T0, C, R, weights)
        self.K_rest = None
        if rest_load_drift is not None:
            if not (rest_load_drift > 0 and np.isfinite(rest_load_drift)):
                raise UserError("controller: kf_rest_load_drift must be a positive number")
            self.K_rest = np.ascontiguousarray(
                filter_gain(model, h, x0, T0, C, R, {**weights, "load_drift": float(rest_load_drift)})[0])
        n = model.n
        self.nx = 2 * (2 + n)
        self.nz = K.shape[0]
        self.K, self.C = K, C
        self._lib = lib = native.load()
        self._sine = oscillator(weights["omega"], h)
        self._gauge_inverse = np.linalg.pinv(self.gauges)
        self._map_out = np.zeros((2 + n, 2))
        self._map0 = self.ee_and_map(model.expand(x0)[0])  # the map before the first reading
        # the kernel keeps pointers to these (kernel/robot_blocks.h: the kf_* sections)
        self._arrays = [np.ascontiguousarray(a, float) for a in (K, C, self._sine, self._gauge_inverse, self._map0)]
        self._buffer = native.block_buffer("kf_size")
        err = lib.lr_kf_init(address(self._buffer), model._pa, *map(address, self._arrays), n, float(h))
        if err:
            raise native.KernelError(err, "controller: nlc-kf's filter")
        if self.K_rest is not None:
            lib.lr_kf_set_rest(address(self._buffer), address(self.K_rest))
        if lib.lr_kf_set_delay(address(self._buffer), self.delay_samples):
            raise UserError(f"controller: nlc-kf's filter takes a delay of at most {DELAY_MAX} samples")
        self._y, self._u, self._F, self._f = np.zeros(6), np.zeros(2), np.zeros(2), np.zeros(2)
        self._q, self._qd = np.zeros(model.nq), np.zeros(model.nq)
        self.bind(address(self._buffer))

    def bind(self, kf_address: int) -> None:
        """Work on the kernel filter at that address (a controller block's own, or ours)."""
        self._address = kf_address
        self._state = state_view(KfState, self._lib.lr_kf_state_ptr(kf_address))
        m = 2 + self.model.n
        self.z = np.ctypeslib.as_array(self._state.z)[:self.nz]  # [x, d, e, s, s'/omega], a view
        self._map = np.ctypeslib.as_array(self._state.map)[:2 * m].reshape(m, 2)
        self._estimate_args = (kf_address, address(self._y), address(self._u), None, 0.0, address(self._q),
                               address(self._qd))

    def blob_sections(self) -> dict[str, np.ndarray]:
        """What the kernel's filter reads ahead-computed (kernel/robot_blocks.h)."""
        K, C, sine, gauge_inverse, map0 = self._arrays
        rest = {} if self.K_rest is None else {"kf_gain_rest": self.K_rest}
        return {"kf_gain": K, "kf_c": C, "kf_sine": sine, "kf_gauge_inv": gauge_inverse, "kf_gauges": self.gauges,
                "kf_map0": map0, **rest}

    @property
    def disturbance(self) -> np.ndarray:
        """[d (2) [N], e (n), s (2) [N], s'/omega (2) [N]]: a view of the estimate."""
        return self.z[self.nx:]

    @property
    def map(self) -> np.ndarray:
        """(J T)^T (m x 2) at the last estimate: a view of the state."""
        return self._map

    @map.setter
    def map(self, value) -> None:
        self._map[:] = value

    @property
    def started(self) -> bool:
        return bool(self._state.started)

    @started.setter
    def started(self, value: bool) -> None:
        self._state.started = int(value)

    def ee_and_map(self, q) -> np.ndarray:
        """(J T)^T (m x 2) at q: the independent coordinates' generalized force per EE force."""
        q = np.ascontiguousarray(q, float)
        if self._lib.lr_kf_map(self.model._pa, address(q), address(self._map_out)):
            raise UserError("controller: nlc-kf's filter models at most two elastic modes")
        return self._map_out.copy()

    def applied(self, u) -> tuple[tuple[float, float], tuple[float, float]]:
        """The cart forces and the EE force that apply u, d, e and the sine to the model.

        The plant takes forces on the carts and at the EE only: the modal force e
        is applied by the EE force of least norm that has it as its modal part,
        its cart part taken off the carts' forces. The map is the last estimate's
        (:attr:`map`, one sample old: it varies with the pose, slowly).
        """
        self._u[:] = u
        err = self._lib.lr_kf_applied(self.model.n, address(self._map), address(self.disturbance),
                                      address(self._u), address(self._F), address(self._f))
        if err:
            raise native.KernelError(err, "controller: nlc-kf's filter")
        return (float(self._F[0]), float(self._F[1])), (float(self._f[0]), float(self._f[1]))

    def estimate(self, y, u_last, w_step=None, rest: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """q, q' at this sample from its reading y; u_last the drive force applied over the last sample;
        w_step (2 + n), if given, the known change of [d, e] over it (lq-kf's ``known_step``); rest the
        share of the rest gain :attr:`K_rest` in this correction (the gains' schedule's)."""
        self._y[:] = y
        self._u[:] = u_last
        args = self._estimate_args
        if w_step is not None or rest:
            w_step = None if w_step is None else np.ascontiguousarray(w_step, float)  # alive over the call
            args = (*args[:3], None if w_step is None else address(w_step), float(rest), *args[5:])
        err = self._lib.lr_kf_estimate(*args)
        if err:
            raise native.KernelError(err, "controller: nlc-kf's filter")
        return self._q.copy(), self._qd.copy()

    def get_state(self) -> dict:
        """The filter's state: the estimate, and with a delay what it keeps at the readings' instant."""
        return {"bytes": ctypes.string_at(ctypes.addressof(self._state), ctypes.sizeof(self._state))}

    def set_state(self, state: dict) -> None:
        ctypes.memmove(ctypes.addressof(self._state), state["bytes"], ctypes.sizeof(self._state))


class NlcKalman(NlcMomentumObserver):
    """nlc-mdob's law on :class:`DisturbanceFilter`'s estimate; see the module docstring."""

    kind = kernel_kind = "nlc-kf"
    rest_filter = True  # on the sensors its filter's modal load slows at rest (kf_rest_load_drift)

    def __init__(self, model, traj, params, **kwargs):
        super().__init__(model, traj, {**params, "load_tau": params["kf_load_tau"]}, **kwargs)

    def _configure(self, params):
        super()._configure(params)
        rest = (float(params["kf_rest_load_drift"])
                if self.rest_filter and str(params["measurement"]) == "sensors" else None)
        self.filter = DisturbanceFilter(self.model, self.h, params, DESIGN["pose"], rest_load_drift=rest)

    def blob_sections(self) -> dict[str, np.ndarray]:
        return {**super().blob_sections(), **self.filter.blob_sections()}

    def _attach(self):
        self.estimator = None  # the filter reads the sensors: the block runs no state estimator
        super()._attach()  # nlc-mdob's views: the load filter (d_load) and the observer's coordinate map
        self.filter.bind(native.load().lr_controller_kf(self.block.address))

    def sample(self, t, y=None, q=None, qd=None):
        if self.measurement == "ideal":
            if q is None or qd is None:
                raise UserError("controller: measurement 'ideal' needs the plant's coordinates")
            y = None  # the block reads the gauges' ideal strain off q
        elif y is None:
            raise UserError("controller: measurement 'sensors' needs the sensor reading")
        else:
            q = qd = None
        return self.block.sample(self.sample_index(t), t, y, q, qd, self._table_reference)

    def estimated_ee_force(self, q) -> np.ndarray:
        """The EE force that would explain the estimate's load and sine (least squares, friction aside)."""
        n, w = self.model.n, self.filter.disturbance
        A = self.filter.ee_and_map(q)[2:]
        return A.T @ np.linalg.solve(A @ A.T, w[2:2 + n]) + w[2 + n:4 + n]

    def disturbance_estimate(self) -> np.ndarray:
        """The estimated generalized disturbance force on p = [s1, s2, qe...] (2 + n) at the last sample:
        d on the carts, e on the modes, and the sine's (J T)^T s (the block's state)."""
        n, w = self.model.n, self.filter.disturbance
        return np.concatenate([w[:2], w[2:2 + n]]) + self.filter.map @ w[2 + n:4 + n]

    def get_state(self):
        return {"u": self.u.copy(), "d_hat": self.d_hat.copy(), "d_load": self.d_load.copy(),
                "filter": self.filter.get_state()}

    def set_state(self, state):
        self.u = np.array(state["u"], float)
        self.d_hat = np.array(state["d_hat"], float)
        self.d_load[:] = state["d_load"]
        self.filter.set_state(state["filter"])
