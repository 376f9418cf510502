"""The state estimator: the coordinates and rates the control laws need, from the sensors alone.

The robot measures y = [s1, s2, s1', s2', eps1, eps2] (model/sensors.py: the
encoders, quantized, and the two strain gauges, noisy, possibly one sample
late); the laws need the full q, q' (the passive angles and the elastic
coordinates and rates included). :class:`StateEstimator` is a Kalman filter
on the plant's independent state x = [s1, s2, qe, s1', s2', qe'] augmented
with a force d on each cart that the model does not know (friction, mostly;
a random walk), with the nonlinear model as predictor and a constant gain:

    z = [x, d],   z_k^- = [Phi(x_{k-1}, u_{k-1} + d_{k-1}), d_{k-1}]   one RK4 step of the plant model
    z_k = z_k^- + K (y_k - C x_k^-)                                   C: y is linear in x

Phi is the very plant stepper (the kernel's lr_plant_step) the simulation uses, fed the
drive force actually applied (after the drive limit). K is the steady-state
Kalman gain of the model linearized at the gain design's pose, sampled with
h. Process noise: d's per-sample increments (RMS ``estimator_drift`` h) and
white forces held over each sample, on each cart (RMS
``estimator_force_noise``) and at the EE in x and y
(``estimator_ee_force_noise``: the EE load and model error). Measurement
noise: the sensors' own (the quantization's variance r^2/12, the gauges'
RMS), known from sensors.ssv, the gauges' at least ``estimator_gauge_noise``
(trusting them less than their noise lowers the filter's bandwidth on the
strain, where unmodelled modes show: docs/results.md "A plant of more modes"). q, q' follow from x in closed form (the loop
closure, model/robot.py ``expand``). The laws see only q, q'; d stays inside
the filter, where it keeps the prediction unbiased under friction.

With a measurement delay of d = n_d samples, y_k is the state at t_k - d: the
filter corrects the estimate at that instant and predicts it forward through
the n_d drive forces applied since (a predictor); the laws get the
prediction for t_k.

The first reading initializes x: s and s' from the encoders, qe by least
squares from the gauges, qe' = 0 and d = 0 (the robot starts at rest).

The gain is designed here (scipy); the per-sample filter is the kernel's
(model/kernel/estimator.c), which the controller block calls.
"""
from __future__ import annotations

import ctypes
import math

import numpy as np

from ...cosim.errors import UserError
from ..model import native
from ..model.block_structs import DELAY_MAX, EstimatorState, FieldViews, state_view
from ..model.linearize import hold_sampled, linearize
from ..model.plant import equilibrium_state
from ..model.robot import RobotModel
from ..model.sensors import SensorParameters

# Variances below which a channel counts as exact: the filter's R stays well conditioned.
_FLOOR = np.array([1e-14, 1e-14, 1e-10, 1e-10, 1e-18, 1e-18])


def whole_samples(name: str, seconds: float, h: float) -> int:
    """``seconds`` of the parameter ``name`` as a whole number of samples of h (UserError otherwise)."""
    samples = int(round(seconds / h))
    if not (math.isfinite(seconds) and seconds >= 0) or abs(seconds / h - samples) > 1e-6:
        raise UserError(f"estimator: {name} ({seconds:g} s) must be 0 or a whole number of samples ({h:g} s)")
    return samples


def actuation_samples(params: dict, h: float) -> int:
    """controller.ssv's actuation_delay in samples: how long a command takes to reach the drives."""
    return whole_samples("actuation_delay", float(params.get("actuation_delay", 0.0)), h)


def delay_samples(sensors: SensorParameters, h: float, params: dict | None = None) -> int:
    """What an estimate must be predicted through, in samples of h: the readings' delay (sensors.ssv's
    measurement_delay) and, with the controller's ``params``, its actuation_delay (the controller computes
    for the instant its command takes effect), together at most the kernel's."""
    samples = whole_samples("measurement_delay", sensors.measurement_delay, h)
    if params is not None:
        samples += actuation_samples(params, h)
    if samples > DELAY_MAX:
        raise UserError(f"estimator: a delay of {samples} samples (measurement and actuation) is more than "
                        f"the kernel's {DELAY_MAX}")
    return samples


def sensor_noise(sensors: SensorParameters, gauge_noise: float = 0.0) -> np.ndarray:
    """R: the sensors' noise variances (SensorParameters.reading_variances), the gauges' at least
    ``gauge_noise``'s, each at least _FLOOR's."""
    return np.diag(np.maximum(sensors.reading_variances(gauge_noise), _FLOOR))


def measurement_matrix(model: RobotModel, gauges: np.ndarray) -> np.ndarray:
    """C (6 x 2(2 + n)) with y = C x for the independent state x."""
    m = 2 + model.n
    C = np.zeros((6, 2 * m))
    C[0, 0] = C[1, 1] = 1.0
    C[2, m] = C[3, m + 1] = 1.0
    C[4:, 2:m] = gauges
    return C


def filter_model(Ad: np.ndarray, Bd: np.ndarray, C: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A_z, B_z, C_z) of the filter on z = [x, d] from the sampled plant (Ad, Bd) and y = C x:
    d, a force on each cart, is held over the sample like the drive force."""
    nx = Ad.shape[0]
    Az = np.block([[Ad, Bd], [np.zeros((2, nx)), np.eye(2)]])
    Bz = np.vstack([Bd, np.zeros((2, 2))])
    Cz = np.hstack([C, np.zeros((C.shape[0], 2))])
    return Az, Bz, Cz


def kalman_gain(model: RobotModel, h: float, pose, C: np.ndarray, R: np.ndarray, force_rms: float,
                ee_force_rms: float, drift: float) -> tuple[np.ndarray, np.ndarray]:
    """Steady-state gain K ((nx + 2) x 6) and prior covariance P of the filter on [x, d], at rest at ``pose``.

    d, a force on each cart [N], is a random walk (per-sample increments of
    RMS ``drift`` h); white forces of RMS ``force_rms`` on each cart and
    ``ee_force_rms`` at the EE (x and y) act besides it, held over each sample.
    """
    x0 = equilibrium_state(model, *pose)
    lin = linearize(model, x0)
    eps = 1e-6
    G_ee = np.column_stack([(model.state_derivative(x0, (0.0, 0.0), e) - model.state_derivative(x0, (0.0, 0.0), -e))
                            / (2 * eps) for e in (np.array([eps, 0.0]), np.array([0.0, eps]))])
    Ad, Gd = hold_sampled(lin.A, np.hstack([lin.B, G_ee]), h)
    nx = Ad.shape[0]
    Az, _, Cz = filter_model(Ad, Gd[:, :2], C)
    W = np.diag([force_rms**2, force_rms**2, ee_force_rms**2, ee_force_rms**2])
    Q = np.zeros((nx + 2, nx + 2))
    Q[:nx, :nx] = Gd @ W @ Gd.T
    Q[nx:, nx:] = (drift * h) ** 2 * np.eye(2)
    Q = 0.5 * (Q + Q.T)
    from scipy.linalg import solve_discrete_are

    P = solve_discrete_are(Az.T, Cz.T, Q, R)
    K = P @ Cz.T @ np.linalg.inv(Cz @ P @ Cz.T + R)
    return K, P


class StateEstimator:
    """q, q' from the sensor channels; see the module docstring.

    Parameters
    ----------
    model : the controller's model
    h : the sample time [s]
    params : the controller's parameters: the robot's (robot.ssv), its
        sensors' (sensors.ssv) and ``estimator_force_noise``,
        ``estimator_ee_force_noise`` [N], ``estimator_drift`` [N/s],
        ``estimator_gauge_noise`` [1]
    pose : EE position [m] of the linearization the gain is designed at

    ``z`` is the estimate [x (2(2 + n)), d (2) [N]] at the latest
    measurement's instant, d the force on the carts the model does not know
    (friction, mostly); :attr:`disturbance` is d.
    """

    def __init__(self, model: RobotModel, h: float, params: dict, pose):
        self.model = model
        self.h = h
        sensors = SensorParameters.from_mapping(params)
        self.gauges = sensors.gauges(model)
        self.delay_samples = delay_samples(sensors, h, params)
        gauge_noise = float(params["estimator_gauge_noise"])
        if not (gauge_noise >= 0 and math.isfinite(gauge_noise)):
            raise UserError(f"estimator: estimator_gauge_noise must be a finite number >= 0, got {gauge_noise}")
        R = sensor_noise(sensors, gauge_noise)
        self.C = measurement_matrix(model, self.gauges)
        force_rms, ee_rms = float(params["estimator_force_noise"]), float(params["estimator_ee_force_noise"])
        drift = float(params["estimator_drift"])
        if not (force_rms > 0 and ee_rms >= 0 and drift > 0 and math.isfinite(force_rms + ee_rms + drift)):
            raise UserError("estimator: estimator_force_noise and estimator_drift must be positive, "
                            "estimator_ee_force_noise >= 0")
        self.K, self.P = kalman_gain(model, h, pose, self.C, R, force_rms, ee_rms, drift)
        self._nx = 2 * (2 + model.n)
        self._gauge_inverse = np.linalg.pinv(self.gauges)
        # the per-sample filter is the kernel's (kernel/estimator.c), on arrays it keeps pointers to
        self._arrays = [np.ascontiguousarray(a, float) for a in (self.K, self.C, self._gauge_inverse)]
        self._buffer = native.block_buffer("estimator_size")
        lib = native.load()
        err = lib.lr_estimator_init(native.address(self._buffer), model._pa, *map(native.address, self._arrays),
                                    model.n, float(h), self.delay_samples)
        if err:
            raise native.KernelError(err, "estimator")
        self._y = np.zeros(6)
        self._u = np.zeros(2)
        self._q, self._qd = np.zeros(model.nq), np.zeros(model.nq)
        self.bind(native.address(self._buffer))

    def bind(self, estimator_address: int) -> None:
        """Work on the kernel estimator at that address (a controller block's own, or ours)."""
        lib = native.load()
        self._address = estimator_address
        self._state = state_view(EstimatorState, lib.lr_estimator_state_ptr(estimator_address))
        self._views = FieldViews(self._state)
        self._estimate_args = (estimator_address, native.address(self._y), native.address(self._q),
                               native.address(self._qd))
        self._estimate_fn, self._commit_fn = lib.lr_estimator_estimate, lib.lr_estimator_commit

    def blob_sections(self) -> dict[str, np.ndarray]:
        """What the kernel's estimator reads ahead-computed (kernel/robot_blocks.h)."""
        return {"gauges": self.gauges, "est_gain": self.K, "est_c": self.C, "gauge_inv": self._gauge_inverse}

    @property
    def z(self) -> np.ndarray | None:
        """[x, d] at the latest reading's instant (None before the first reading)."""
        if not self._state.has_z:
            return None
        return self._views["z"][:self._nx + 2].copy()

    @property
    def q_hat(self) -> np.ndarray | None:
        """The last estimate handed to the laws (None before the first reading)."""
        return self._views["q_hat"][:self.model.nq].copy() if self._state.has_z else None

    @property
    def qd_hat(self) -> np.ndarray | None:
        return self._views["qd_hat"][:self.model.nq].copy() if self._state.has_z else None

    @property
    def disturbance(self) -> np.ndarray:
        """d [N] (2,): the estimated force on the carts (zeros before the first reading)."""
        z = self.z
        return np.zeros(2) if z is None else z[self._nx:]

    def estimate(self, y) -> tuple[np.ndarray, np.ndarray]:
        """q, q' (nq each) at this sample from its reading y (6 channels)."""
        self._y[:] = y
        err = self._estimate_fn(*self._estimate_args)
        if err:
            raise native.KernelError(err, "estimator")
        return self._q.copy(), self._qd.copy()

    def commit(self, u) -> None:
        """The drive force applied from this sample on (after the limit)."""
        self._u[:] = u
        self._commit_fn(self._address, native.address(self._u))

    def get_state(self) -> bytes:
        return ctypes.string_at(ctypes.addressof(self._state), ctypes.sizeof(EstimatorState))

    def set_state(self, state: bytes) -> None:
        ctypes.memmove(ctypes.addressof(self._state), state, ctypes.sizeof(EstimatorState))
