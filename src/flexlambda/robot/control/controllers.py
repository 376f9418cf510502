"""The sampled controllers: ff, fl, nlc, nlc-dob, nlc-mdob.

Each runs at its sample time h on the full coordinates q, q' (exact or
estimated, see below) and holds its output until the next sample (zero-order
hold). One sign convention throughout: e = q - q_d.

- ``ff``: the hold-aware flexible feedforward alone (open loop).
- ``fl``: the earlier feedback-linearization controller, read here as
  computed torque on the actuated coordinates with the rigid model and the
  rigid feedforward (qe_d = 0).
- ``nlc``: eq. (5) with q_d'' included:
  u = B_u^+ (M (q_d'' - K_P e - K_D e') - f), B_u^+ the left inverse.
- ``nlc-dob``: eq. (13)-(15), the same law minus the paper's observer estimate.
- ``nlc-mdob``: the same law with a momentum observer on every independent
  coordinate (control/observers.py) whose estimate enters the law as a known
  force, and the desired configuration re-solved so that the link, deflected
  by the estimated load, still puts the EE on the path.

The feedforward of every model-based controller is hold-aware: the law adds
the difference between the mean of u_ff over the coming sample and u_ff at
the sample instant, so along q_d it applies exactly what the open-loop
feedforward would.

What every controller reads is set by ``measurement`` (controller.ssv):
``ideal`` hands the laws the plant's exact q, q' (the paper's simulation);
``sensors`` hands them what the state estimator (control/estimators.py)
reconstructs from the encoders and the strain gauges alone. Either way
:meth:`SampledController.sample` is the entry point. Every law's command is
saturated at the drive limit ``u_max`` per drive before it is applied, and
every integrating observer sees the applied (saturated) command or stops
integrating into the limit (anti-windup).
"""
from __future__ import annotations

import numpy as np

from ...cosim.errors import UserError
from ..model.native import address
from ..model.robot import DynamicsBuffers, RobotModel
from .estimators import StateEstimator
from .feedforward import FeedforwardTable, feedforward
from .design import DESIGN
from .observers import MomentumObserver, PaperObserver
from .trajectory import Trajectory, TrajectoryParameters

KINDS = ("ff", "fl", "nlc", "nlc-dob", "nlc-mdob", "nlc-kf")
MEASUREMENTS = ("ideal", "sensors")


def matrix_parameter(params: dict, name: str, rows: int, cols: int) -> np.ndarray:
    """A matrix stored as scalars NAME_r_c (1-based) in a parameter set."""
    try:
        return np.array([[float(params[f"{name}_{r + 1}_{c + 1}"]) for c in range(cols)] for r in range(rows)])
    except KeyError as exc:
        raise UserError(f"controller: missing gain {exc.args[0]} (for a {rows}x{cols} {name})") from None


class SampledController:
    """Common part: the model, the tables and the sample bookkeeping."""

    kind = "base"

    def __init__(self, model: RobotModel, traj: Trajectory, params: dict, *,
                 flexible: FeedforwardTable, rigid: FeedforwardTable | None = None):
        self.model = model
        self.traj = traj
        self.h = float(params["sample_time"])
        if not self.h > 0:
            raise UserError("controller: sample_time must be positive")
        self.flexible = flexible
        self.rigid = rigid
        self.table = flexible
        self._buffers = DynamicsBuffers(model)
        self.d_hat = np.zeros(2)
        self.u = np.zeros(2)
        self.u_max = float(params["u_max"])
        if not self.u_max > 0:
            raise UserError("controller: u_max must be positive")
        self.measurement = str(params["measurement"])
        if self.measurement not in MEASUREMENTS:
            raise UserError(f"controller: unknown measurement '{self.measurement}' "
                            f"(choose from {', '.join(MEASUREMENTS)})")
        self.estimator = (StateEstimator(model, self.h, params, DESIGN["pose"])
                          if self.measurement == "sensors" else None)
        # desired() at a grid point is one list look-up
        self._grid = (float(flexible.t[0]), flexible.dt, len(flexible.t))
        self._desired_rows = list(zip(flexible.r[:, 0].tolist(), flexible.r[:, 1].tolist(),
                                      flexible.strain.tolist()))

    def _setup_hold(self, table: FeedforwardTable) -> None:
        self.table = table
        means = table.hold_means(self.h)
        per = int(round(self.h / table.dt))
        at_samples = table.u[: len(means) * per : per]
        self._hold_means = means
        self._hold_correction = means - at_samples
        self._hold_floats = [tuple(row) for row in self._hold_correction.tolist()]
        self._setup_sample_rows(table, per)

    def _setup_sample_rows(self, table: FeedforwardTable, per: int) -> None:
        """[q_d, q_d', q_d''] at every sample instant, one row each, for the kernel's control laws.

        The last row is the table's end, where sample() holds the motion.
        """
        if table.t[0] != 0.0:
            raise ValueError("the feedforward table must start at t = 0, the first sample")
        picks = list(range(0, len(table.t), per))
        if picks[-1] != len(table.t) - 1:
            picks.append(len(table.t) - 1)
        self._sample_rows = np.ascontiguousarray(np.hstack([table.q[picks], table.qd[picks], table.qdd[picks]]))
        self._rows_address = address(self._sample_rows)
        self._row_bytes = self._sample_rows.strides[0]
        self._last_row = len(picks) - 1
        self._on_sample = 1e-9 * table.dt  # what sample() takes for a grid point
        self._off_sample_row = np.zeros(self._sample_rows.shape[1])
        self._off_sample_address = address(self._off_sample_row)

    def sample_index(self, t: float) -> int:
        return int(round(t / self.h))

    def hold_correction(self, k: int) -> np.ndarray:
        return self._hold_correction[k] if k < len(self._hold_correction) else np.zeros(2)

    def _hold(self, k: int) -> tuple[float, float]:
        """hold_correction(k) as plain floats."""
        return self._hold_floats[k] if k < len(self._hold_floats) else (0.0, 0.0)

    def _reference_address(self, t: float, k: int) -> int:
        """Address of [q_d, q_d', q_d''] at t, the instant of sample k (or off the samples)."""
        if k >= 0 and abs(t - k * self.h) < self._on_sample:
            return self._rows_address + min(k, self._last_row) * self._row_bytes
        q_d, qd_d, qdd_d, _ = self.table.sample(t)
        return self._reference_row(q_d, qd_d, qdd_d)

    def _reference_row(self, q_d, qd_d, qdd_d) -> int:
        """Address of a row holding the given q_d, q_d', q_d''."""
        row, nq = self._off_sample_row, self.model.nq
        row[:nq], row[nq:2 * nq], row[2 * nq:] = q_d, qd_d, qdd_d
        return self._off_sample_address

    def desired(self, t: float) -> tuple[float, float, float]:
        """x_ee_d, y_ee_d, strain_d at t (the path and the flexible feedforward's strain).

        Looked up in the feedforward table, which holds the path on its grid
        (and its end point beyond); off the grid the path is evaluated.
        """
        t0, dt, size = self._grid
        x = (t - t0) / dt
        k = int(round(x))
        if k >= size - 1:
            return self._desired_rows[-1]
        if k >= 0 and abs(x - k) < 1e-9:
            return self._desired_rows[k]
        pos = self.traj.evaluate(t)[0]
        return float(pos[0]), float(pos[1]), self._desired_rows[self.flexible.index(t)][2]

    def sample(self, t: float, y=None, q=None, qd=None) -> np.ndarray:
        """The drive force [N] (2,) from this sample on: the law on what ``measurement`` reads.

        ``y`` is the sensor reading (model/sensors.py CHANNELS, 6 values),
        ``q``, ``qd`` the plant's exact coordinates (nq each); ``ideal`` needs
        these, ``sensors`` only y.
        """
        estimator = self.estimator
        if estimator is None:
            if q is None or qd is None:
                raise UserError("controller: measurement 'ideal' needs the plant's coordinates")
            return self.update(t, q, qd)
        if y is None:
            raise UserError("controller: measurement 'sensors' needs the sensor reading")
        q_hat, qd_hat = estimator.estimate(y)
        u = self.update(t, q_hat, qd_hat)
        estimator.commit(u)
        return u

    def update(self, t: float, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """The law at sample instant t on (q, qd) as the laws take them; the command, limited."""
        raise NotImplementedError

    def limit(self, u1: float, u2: float) -> np.ndarray:
        """The command saturated at the drive limit: each drive within [-u_max, u_max]."""
        m = self.u_max
        return np.array((min(max(u1, -m), m), min(max(u2, -m), m)))

    def get_state(self) -> dict:
        state = {"u": self.u.copy(), "d_hat": self.d_hat.copy()}
        if self.estimator is not None:
            state["estimator"] = self.estimator.get_state()
        return state

    def set_state(self, state: dict) -> None:
        self.u = np.array(state["u"], float)
        self.d_hat = np.array(state["d_hat"], float)
        if self.estimator is not None:
            self.estimator.set_state(state["estimator"])


class FeedforwardOnly(SampledController):
    kind = "ff"

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._setup_hold(self.flexible)

    def update(self, t, q, qd):
        k = self.sample_index(t)
        self.u = self.limit(*self._hold_means[min(k, len(self._hold_means) - 1)])
        return self.u


class NonlinearController(SampledController):
    """Eq. (5): u = B_u^+ (M (q_d'' - K_P e - K_D e') - f) (+ the hold correction).

    The law is evaluated by the kernel (lr_nlc_law) in one call per sample.
    """

    kind = "nlc"

    def __init__(self, model, traj, params, **kwargs):
        super().__init__(model, traj, params, **kwargs)
        self._setup_hold(self.flexible)
        nq = model.nq
        # K_P, K_D stacked for the kernel, and views of them
        self._gains = np.vstack([matrix_parameter(params, "KP", nq, nq), matrix_parameter(params, "KD", nq, nq)])
        self._gains_address = address(self._gains)
        self.K_P, self.K_D = self._gains[:nq], self._gains[nq:]

    def law(self, q, qd, q_d, qd_d, qdd_d, Q=None) -> np.ndarray:
        """Eq. (5) at (q, qd) towards (q_d, q_d', q_d''), less a known applied generalized force Q."""
        out = self._buffers.nlc_law(q, qd, self._reference_row(q_d, qd_d, qdd_d), self._gains_address, Q)
        return np.array(out[:2])

    def update(self, t, q, qd):
        k = int(round(t / self.h))
        u1, u2 = self._buffers.nlc_law(q, qd, self._reference_address(t, k), self._gains_address)[:2]
        h1, h2 = self._hold(k)
        self.u = self.limit(u1 + h1, u2 + h2)
        return self.u


class NlcPaperObserver(NonlinearController):
    """Eq. (13)-(15): the nonlinear controller minus the paper's observer estimate."""

    kind = "nlc-dob"

    def __init__(self, model, traj, params, **kwargs):
        super().__init__(model, traj, params, **kwargs)
        H = matrix_parameter(params, "H", 2, 2)
        P = matrix_parameter(params, "P", 2, 2)
        self.observer = PaperObserver(H, P, self.h)

    def update(self, t, q, qd):
        k = int(round(t / self.h))
        # u = law - d_hat, then the kernel advances d_hat (eq. 15) over the sample that starts now
        d_hat = self.observer.block[8:]  # the kernel advances it in place
        before = d_hat.tolist()
        u1, u2, d1, d2 = self._buffers.nlc_dob_law(q, qd, self._reference_address(t, k), self._gains_address,
                                                   self.observer.address)
        h1, h2 = self._hold(k)
        u1, u2 = u1 + h1, u2 + h2
        self.u = self.limit(u1, u2)
        # anti-windup (conditional integration): a drive at its limit keeps its estimate
        # where it was if the advance would drive the command (law - d_hat) further into it
        m = self.u_max
        for i, ui in enumerate((u1, u2)):
            if (ui > m and d_hat[i] < before[i]) or (ui < -m and d_hat[i] > before[i]):
                d_hat[i] = before[i]
        self.d_hat = np.array((d1, d2))  # the estimate this command used
        return self.u

    def get_state(self):
        return {**super().get_state(), **{f"obs_{k}": v for k, v in self.observer.get_state().items()}}

    def set_state(self, state):
        super().set_state(state)
        self.observer.set_state({k[4:]: v for k, v in state.items() if k.startswith("obs_")})


class NlcMomentumObserver(NonlinearController):
    """Our controller: momentum observer on all coordinates, load carried in the desired state."""

    kind = "nlc-mdob"

    def __init__(self, model, traj, params, **kwargs):
        super().__init__(model, traj, params, **kwargs)
        self.observer = MomentumObserver(model, self.h, float(params["observer_tau"]))
        # The desired configuration is re-solved for the slowly varying part of the
        # estimate, the load: its fast part is mostly model error (e.g. a wrong EE
        # mass shows as a force that follows the acceleration), and feeding that
        # through the inversion of the non-minimum-phase EE output closes a fast loop
        # (unfiltered it went unstable for an EE 16 % lighter than modelled, with
        # load_tau = 15 ms at about 30 %: docs/sweep.md).
        load_tau = float(params["load_tau"])
        if not load_tau >= self.h:
            raise UserError("controller: load_tau must be at least one sample")
        self._load_gain = self.h / load_tau
        # [gain, Kee^-1, d_load] for the kernel (lr_load_reference), which filters d_load in place
        n = model.n
        self._load = np.concatenate([[self._load_gain], np.linalg.inv(model.link.Kee).ravel(), np.zeros(2 + n)])
        self._load_address = address(self._load)
        self.d_load = self._load[1 + n * n:]
        # the EE's [pos, vel, acc] at every sample instant of the table's rows, and a row for other instants
        self._path_rows = np.ascontiguousarray(
            [np.concatenate(self.traj.evaluate(k * self.h)[:3]) for k in range(self._last_row + 1)])
        self._path_address = address(self._path_rows)
        self._off_sample_path = np.zeros(6)

    def estimated_ee_force(self, q) -> np.ndarray:
        """The EE force that would explain the estimate (no friction assumed): least squares."""
        _, J, _ = self.model.ee(q)
        T = self.observer.coordinate_map(self.model.constraint(q)[1])
        JT = (J @ T).T  # independent generalized force per EE force
        return np.linalg.lstsq(JT, self.observer.d_hat, rcond=None)[0]

    def _path(self, t: float, k: int) -> int:
        """Address of the EE's [pos, vel, acc] at t, the instant of sample k (or off the samples)."""
        if 0 <= k <= self._last_row and abs(t - k * self.h) < self._on_sample:
            return self._path_address + k * self._path_rows.strides[0]
        self._off_sample_path[:] = np.concatenate(self.traj.evaluate(t)[:3])
        return address(self._off_sample_path)

    def reference(self, t: float, k: int) -> int:
        """Address of q_d, q_d', q_d'' re-solved for the load estimate ``d_load``, once filtered.

        The link deflects under the modal part of the load; the rigid
        configuration moves so that the deflected EE stays on the path.
        """
        return self._buffers.load_reference(self._reference_address(t, k), self._path(t, k), self._load_address,
                                            self.observer.estimate_address)

    def update(self, t, q, qd):
        k = int(round(t / self.h))
        observer = self.observer
        observer.update(q, qd, self.u if k > 0 else None)
        ref = self.reference(t, k)
        # the estimate enters the law as a known applied force (the kernel adds its constraint force)
        u1, u2 = self._buffers.nlc_law(q, qd, ref, self._gains_address, Q_address=observer.force_address)[:2]
        h1, h2 = self._hold(k)
        # The observer commits the applied (limited) force: its momentum balance then
        # holds with what the drives really gave, so a saturated drive does not wind
        # the estimate up with the force it could not deliver.
        self.u = self.limit(u1 + h1, u2 + h2)
        self.d_hat = observer.estimate[:2].copy()
        observer.commit(q, qd, self.u)
        return self.u

    def get_state(self):
        return {**super().get_state(), "d_load": self.d_load.copy(),
                **{f"obs_{k}": v for k, v in self.observer.get_state().items()}}

    def set_state(self, state):
        super().set_state(state)
        self.d_load[:] = state["d_load"]
        self.observer.set_state({k[4:]: v for k, v in state.items() if k.startswith("obs_")})


class RigidComputedTorque(SampledController):
    """``fl``: computed torque on s1, s2 with the rigid model and the rigid feedforward."""

    kind = "fl"

    def __init__(self, model, traj, params, **kwargs):
        super().__init__(model, traj, params, **kwargs)
        if self.rigid is None:
            raise ValueError("fl needs the rigid feedforward")
        self._setup_hold(self.rigid)
        w, zeta = float(params["fl_omega"]), float(params["fl_zeta"])
        self.kp, self.kd = w * w, 2.0 * zeta * w

    def law(self, q, qd, q_d, qd_d, qdd_d) -> np.ndarray:
        """The drive forces that give the rigid mechanism s'' = s_d'' - kp (s - s_d) - kd (s' - s_d')."""
        return np.array(self._buffers.fl_law(q, qd, self._reference_row(q_d, qd_d, qdd_d), self.kp, self.kd))

    def update(self, t, q, qd):
        k = int(round(t / self.h))
        u1, u2 = self._buffers.fl_law(q, qd, self._reference_address(t, k), self.kp, self.kd)
        h1, h2 = self._hold(k)
        self.u = self.limit(u1 + h1, u2 + h2)
        return self.u


_CLASSES = {c.kind: c for c in (FeedforwardOnly, RigidComputedTorque, NonlinearController, NlcPaperObserver,
                                NlcMomentumObserver)}


def _register_nlc_kf() -> None:
    """nlc-kf (control/nlc_kf.py) builds on nlc-mdob's class, so it registers after it."""
    from .nlc_kf import NlcKalman

    _CLASSES[NlcKalman.kind] = NlcKalman


_register_nlc_kf()


def trajectory_from(params: dict) -> Trajectory:
    return Trajectory(TrajectoryParameters.from_mapping(params))


def build_controller(params: dict, *, model: RobotModel | None = None, cache=True) -> SampledController:
    """The controller named by ``params['controller']`` with its feedforward.

    ``params`` holds the robot's parameters (the controller's model) and the
    controller's (ssp/controller.ssv, ssp/gains.ssv).
    """
    kind = str(params.get("controller", ""))
    if kind not in _CLASSES:
        raise UserError(f"unknown controller '{kind}' (choose from {', '.join(KINDS)})")
    model = model or RobotModel(params)
    traj = trajectory_from(params)
    horizon = float(params["ff_horizon"])
    if not horizon > traj.t_end:
        raise UserError("controller: ff_horizon must extend past the end of the motion")
    flexible = feedforward(model, traj, horizon, kind="flexible", cache=cache)
    rigid = feedforward(model, traj, horizon, kind="rigid", cache=cache) if kind == "fl" else None
    return _CLASSES[kind](model, traj, params, flexible=flexible, rigid=rigid)
