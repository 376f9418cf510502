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

Where it is computed: a sample is one call of the kernel's controller block
(model/kernel/controller_block.c: the reference row, the law, the hold
correction, the limit, the anti-windup, the observers, the estimator); the
classes here design what it reads (the tables, the gains, the Kalman gain),
hand it over as settings and one blob (control/blob.py, docs/control.md §9)
and state the laws in Python for the tests.
"""
from __future__ import annotations

import numpy as np

from ...cosim.errors import UserError
from ..model.block_structs import DOB_BLOCK, KIND_CODES, MEASUREMENT_CODES, ControllerSettings
from ..model.native import address
from ..model.robot import DynamicsBuffers, RobotModel
from .blob import write_blob
from .controller_block import ControllerBlock
from .estimators import StateEstimator, actuation_samples
from .feedforward import FeedforwardTable, feedforward
from .design import DESIGN
from .observers import MomentumObserver, PaperObserver
from .trajectory import Trajectory, TrajectoryParameters

from .kinds import KINDS
MEASUREMENTS = ("ideal", "sensors")


def matrix_parameter(params: dict, name: str, rows: int, cols: int) -> np.ndarray:
    """A matrix stored as scalars NAME_r_c (1-based) in a parameter set."""
    try:
        return np.array([[float(params[f"{name}_{r + 1}_{c + 1}"]) for c in range(cols)] for r in range(rows)])
    except KeyError as exc:
        raise UserError(f"controller: missing gain {exc.args[0]} (for a {rows}x{cols} {name})") from None


def path_position(positions: np.ndarray, path) -> np.ndarray:
    """How far along the straight path (0 at its start, 1 at its end) each EE position (rows) lies;
    ``path`` the TrajectoryParameters."""
    a = np.array([path.x_start, path.y_start])
    d = np.array([path.x_end, path.y_end]) - a
    return (np.asarray(positions, float) - a) @ d / (d @ d)


def rest_blend(along, start: float, end: float) -> np.ndarray:
    """The rest gains' weight w at path positions ``along``: 0 until ``start``, 1 from ``end`` on,
    linear between."""
    if not 0.0 <= start < end <= 1.0:
        raise UserError(f"controller: rest_blend_from ({start:g}) and rest_blend_to ({end:g}) must satisfy "
                        "0 <= from < to <= 1")
    return np.clip((np.asarray(along, float) - start) / (end - start), 0.0, 1.0)


class SampledController:
    """Common part: the model, the tables, the blob and the kernel's controller block.

    A kind's class designs what it needs (:meth:`_configure`: tables, gains)
    and states its law in Python for the tests (``law``); the per-sample
    orchestration is the kernel's (kernel/controller_block.c).
    """

    kind = "base"
    kernel_kind = "ff"  # the block's kind (LR_KIND_*): a subclass without a case of its own runs its parent's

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
        self.u_max = float(params["u_max"])
        if not self.u_max > 0:
            raise UserError("controller: u_max must be positive")
        self.measurement = str(params["measurement"])
        if self.measurement not in MEASUREMENTS:
            raise UserError(f"controller: unknown measurement '{self.measurement}' "
                            f"(choose from {', '.join(MEASUREMENTS)})")
        # samples from a command's computation to its effect: the block computes for that instant and its
        # estimator predicts the state to it (docs/control.md §6, "Delay"); the exact state has no prediction
        self.ahead = actuation_samples(params, self.h)
        if self.ahead and self.measurement != "sensors":
            raise UserError("controller: an actuation_delay needs measurement = sensors (the estimator predicts "
                            "the state to the instant the command takes effect)")
        self.estimator = (StateEstimator(model, self.h, params, DESIGN["pose"])
                          if self.measurement == "sensors" else None)
        self._settings = ControllerSettings(kind=KIND_CODES[self.kernel_kind],
                                            measurement=MEASUREMENT_CODES[self.measurement], u_max=self.u_max)
        self._configure(params)
        self.block = ControllerBlock(self._settings, write_blob(self.blob_sections()), model.nq,
                                     ahead_time=self.ahead * self.h)
        self._attach()

    # -- design (Python) -------------------------------------------------------
    def _configure(self, params: dict) -> None:
        """The kind's tables and settings (the hold-aware flexible feedforward unless overridden)."""
        self._setup_hold(self.flexible)

    def _attach(self) -> None:
        """Views of what the kind keeps in the block's state (observers)."""
        if self.estimator is not None:
            self.estimator.bind(self.block.estimator_address)

    def _setup_hold(self, table: FeedforwardTable) -> None:
        self.table = table
        means = table.hold_means(self.h)
        per = int(round(self.h / table.dt))
        at_samples = table.u[: len(means) * per : per]
        self._hold_means = means
        self._hold_correction = means - at_samples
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
        self._last_row = len(picks) - 1
        # the EE's [pos, vel, acc] at the same instants (nlc-mdob's re-solved reference)
        self._path_rows = np.ascontiguousarray(
            np.hstack(self.traj.at_samples(np.arange(self._last_row + 1) * self.h)[:3]))

    def blob_sections(self) -> dict[str, np.ndarray]:
        """What the kernel's controller reads ahead-computed (model/kernel/robot_blocks.h names them)."""
        model, flexible = self.model, self.flexible
        n, p = model.n, self.traj.parameters
        reader = self.estimator if self.estimator is not None else getattr(self, "filter", None)  # nlc-kf's reads
        delay = reader.delay_samples if reader is not None else 0
        sections = {
            "meta": [1.0, KIND_CODES[self.kernel_kind], n, self.h, float(flexible.t[0]), flexible.dt, delay,
                     float(self.ahead)],
            "model_p": model.p,
            "sample_rows": self._sample_rows,
            "hold_means": self._hold_means,
            "hold_corr": self._hold_correction,
            "path_rows": self._path_rows,
            "desired": np.column_stack([flexible.r, flexible.strain]),
            "trajectory": [p.x_start, p.y_start, p.x_end, p.y_end, p.t_m, p.T],
            "kee_inv": np.linalg.inv(model.link.Kee),
        }
        if self.estimator is not None:
            sections.update(self.estimator.blob_sections())
        return sections

    # -- per sample (the kernel) -------------------------------------------------
    def sample_index(self, t: float) -> int:
        return int(round(t / self.h))

    def hold_correction(self, k: int) -> np.ndarray:
        return self._hold_correction[k] if k < len(self._hold_correction) else np.zeros(2)

    def _table_reference(self, t: float) -> np.ndarray:
        """[q_d, q_d', q_d''] at t off the sample instants: the table interpolated."""
        q_d, qd_d, qdd_d, _ = self.table.sample(t)
        return np.concatenate([q_d, qd_d, qdd_d])

    def _reference_row(self, q_d, qd_d, qdd_d) -> int:
        """Address of a row holding the given q_d, q_d', q_d'' (for :meth:`law`)."""
        nq = self.model.nq
        row = self._law_row = np.empty(3 * nq)
        row[:nq], row[nq:2 * nq], row[2 * nq:] = q_d, qd_d, qdd_d
        return address(row)

    def desired(self, t: float) -> tuple[float, float, float]:
        """x_ee_d, y_ee_d, strain_d at t (the path and the flexible feedforward's strain).

        Looked up in the feedforward table, which holds the path on its grid
        (and its end point beyond); off the grid the path is evaluated.
        """
        return self.block.desired(t)

    def sample(self, t: float, y=None, q=None, qd=None) -> np.ndarray:
        """The drive force [N] (2,) from this sample on: the law on what ``measurement`` reads.

        ``y`` is the sensor reading (model/sensors.py CHANNELS, 6 values),
        ``q``, ``qd`` the plant's exact coordinates (nq each); ``ideal`` needs
        these, ``sensors`` only y.
        """
        if self.estimator is None:
            if q is None or qd is None:
                raise UserError("controller: measurement 'ideal' needs the plant's coordinates")
            y = None
        elif y is None:
            raise UserError("controller: measurement 'sensors' needs the sensor reading")
        else:
            q = qd = None
        return self.block.sample(int(round(t / self.h)), t, y, q, qd, self._table_reference)

    def update(self, t: float, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """The law at sample instant t on (q, qd) as the laws take them; the command, limited."""
        return self.block.update(int(round(t / self.h)), t, q, qd, self._table_reference)

    @property
    def u(self) -> np.ndarray:
        """The command held since the last sample [N] (2,)."""
        return self.block.doubles("u").copy()

    @u.setter
    def u(self, value) -> None:
        self.block.doubles("u")[:] = value

    @property
    def d_hat(self) -> np.ndarray:
        """The disturbance estimate the last command used [N] (2,) (zeros without an observer)."""
        return self.block.doubles("d_hat").copy()

    @d_hat.setter
    def d_hat(self, value) -> None:
        self.block.doubles("d_hat")[:] = value

    # -- for a kind whose sample is still Python (no case in controller_block.c yet) ------
    # It overrides sample()/update() and composes the kernel's laws with these, which
    # read the same tables as the block; test_controller_blob.py checks them against it.
    def _hold(self, k: int) -> tuple[float, float]:
        """The hold correction of sample k as plain floats (zeros beyond the table)."""
        return tuple(self._hold_correction[k].tolist()) if 0 <= k < len(self._hold_correction) else (0.0, 0.0)

    def _on_sample(self, t: float, k: int) -> bool:
        return k >= 0 and abs(t - k * self.h) < 1e-9 * self.flexible.dt

    def _reference_address(self, t: float, k: int) -> int:
        """Address of [q_d, q_d', q_d''] at t, the instant of sample k (or off the samples)."""
        if self._on_sample(t, k):
            rows = self._sample_rows
            return address(rows) + min(k, self._last_row) * rows.strides[0]
        return self._reference_row(*self.table.sample(t)[:3])

    def limit(self, u1: float, u2: float) -> np.ndarray:
        """The command saturated at the drive limit, as the block limits it."""
        m = self.u_max
        return np.array((min(max(u1, -m), m), min(max(u2, -m), m)))

    def get_state(self) -> bytes:
        """The block's state, plain bytes (the estimator's and the observers' included)."""
        return self.block.get_state()

    def set_state(self, state: bytes) -> None:
        self.block.set_state(state)


class FeedforwardOnly(SampledController):
    kind = kernel_kind = "ff"


class NonlinearController(SampledController):
    """Eq. (5): u = B_u^+ (M (q_d'' - K_P e - K_D e') - f) (+ the hold correction).

    The law is evaluated by the kernel (lr_nlc_law) in one call per sample.
    """

    kind = kernel_kind = "nlc"

    def _configure(self, params):
        super()._configure(params)
        nq = self.model.nq
        # K_P, K_D stacked for the kernel, and views of them
        self._gains = np.vstack([matrix_parameter(params, "KP", nq, nq), matrix_parameter(params, "KD", nq, nq)])
        self._gains_address = address(self._gains)
        self.K_P, self.K_D = self._gains[:nq], self._gains[nq:]
        self._settings.KP[:nq * nq] = self.K_P.ravel().tolist()
        self._settings.KD[:nq * nq] = self.K_D.ravel().tolist()
        self.rest_gains = self.gain_blend = None
        if self.measurement == "sensors":  # the gains' schedule (docs/control.md §4, "Spillover")
            self.rest_gains = np.vstack([matrix_parameter(params, "KPR", nq, nq),
                                         matrix_parameter(params, "KDR", nq, nq)])
            self._rest_blend = float(params["rest_blend_from"]), float(params["rest_blend_to"])
            self.gain_blend = rest_blend(path_position(self._path_rows[:, :2], self.traj.parameters),
                                         *self._rest_blend)

    def blended_gains(self, w: float) -> np.ndarray:
        """(1 - w) [K_P; K_D] + w [K_PR; K_DR] (2 nq x nq), as the kernel blends them."""
        return self._gains if w == 0.0 else self._gains + w * (self.rest_gains - self._gains)

    def gains_at(self, k: int) -> np.ndarray:
        """[K_P; K_D] (2 nq x nq) the block's law takes at sample k."""
        if self.gain_blend is None:
            return self._gains
        return self.blended_gains(self.gain_blend[min(max(k, 0), len(self.gain_blend) - 1)])

    def gains_along(self, along: float) -> np.ndarray:
        """[K_P; K_D] the law takes at rest at that path position (the sensors' schedule; else the shipped)."""
        if self.gain_blend is None:
            return self._gains
        return self.blended_gains(float(rest_blend(along, *self._rest_blend)))

    def blob_sections(self) -> dict[str, np.ndarray]:
        sections = super().blob_sections()
        if self.gain_blend is not None:
            sections.update(rest_gains=self.rest_gains, gain_blend=self.gain_blend[:, None])
        return sections

    def law(self, q, qd, q_d, qd_d, qdd_d, Q=None, gains=None) -> np.ndarray:
        """Eq. (5) at (q, qd) towards (q_d, q_d', q_d''), less a known applied generalized force Q;
        ``gains`` [K_P; K_D] in place of the shipped ones."""
        if gains is None:
            gains_address = self._gains_address
        else:
            self._law_gains = np.ascontiguousarray(gains, float)
            gains_address = address(self._law_gains)
        out = self._buffers.nlc_law(q, qd, self._reference_row(q_d, qd_d, qdd_d), gains_address, Q)
        return np.array(out[:2])


class NlcPaperObserver(NonlinearController):
    """Eq. (13)-(15): the nonlinear controller minus the paper's observer estimate."""

    kind = kernel_kind = "nlc-dob"

    def _configure(self, params):
        super()._configure(params)
        H = matrix_parameter(params, "H", 2, 2)
        P = matrix_parameter(params, "P", 2, 2)
        self._settings.H[:] = H.ravel().tolist()
        self._settings.P[:] = P.ravel().tolist()
        self._observer_design = (H, P)

    def _attach(self):
        super()._attach()
        H, P = self._observer_design
        self.observer = PaperObserver(H, P, self.h, block=self.block.doubles("observer", 0, DOB_BLOCK))

    def disturbance_estimate(self) -> np.ndarray:
        """The generalized disturbance on p = [s1, s2, qe] (2 + n) the last command used: eq. (15)'s
        d_hat on the drives, nothing on the elastic coordinates (the law compensates none there)."""
        return np.r_[self.d_hat, np.zeros(self.model.n)]


class NlcMomentumObserver(NonlinearController):
    """Our controller: momentum observer on all coordinates, load carried in the desired state."""

    kind = kernel_kind = "nlc-mdob"

    def _configure(self, params):
        super()._configure(params)
        self._observer_tau = float(params["observer_tau"])
        if not self._observer_tau >= self.h:
            raise ValueError("the observer time constant must be at least one sample")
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
        self._settings.observer_tau, self._settings.load_tau = self._observer_tau, load_tau

    def _attach(self):
        super()._attach()
        model, block = self.model, self.block
        size = 4 + 2 * model.nq + 2 * (2 + model.n) + model.nq
        self.observer = MomentumObserver(model, self.h, self._observer_tau, block=block.doubles("observer", 0, size),
                                         has_last=block.int32("has_last"))
        n = model.n
        self.d_load = block.doubles("load", 1 + n * n, 1 + n * n + 2 + n)  # filtered in place by the kernel
        self._load_address = address(block.doubles("load"))  # [gain, Kee^-1, d_load] for lr_load_reference

    def disturbance_estimate(self) -> np.ndarray:
        """The generalized disturbance on p = [s1, s2, qe] (2 + n) at the last sample: the momentum
        observer's d_hat, which is that quantity already."""
        return self.observer.d_hat

    def _path(self, t: float, k: int) -> int:
        """Address of the EE's [pos, vel, acc] at t, the instant of sample k (or off the samples)."""
        if k <= self._last_row and self._on_sample(t, k):
            return address(self._path_rows) + k * self._path_rows.strides[0]
        self._off_sample_path = np.concatenate(self.traj.evaluate(t)[:3])
        return address(self._off_sample_path)

    def estimated_ee_force(self, q) -> np.ndarray:
        """The EE force that would explain the estimate (no friction assumed): least squares."""
        _, J, _ = self.model.ee(q)
        T = self.observer.coordinate_map(self.model.constraint(q)[1])
        JT = (J @ T).T  # independent generalized force per EE force
        return np.linalg.lstsq(JT, self.observer.d_hat, rcond=None)[0]


class RigidComputedTorque(SampledController):
    """``fl``: computed torque on s1, s2 with the rigid model and the rigid feedforward."""

    kind = kernel_kind = "fl"

    def _configure(self, params):
        if self.rigid is None:
            raise ValueError("fl needs the rigid feedforward")
        self._setup_hold(self.rigid)
        w, zeta = float(params["fl_omega"]), float(params["fl_zeta"])
        self.kp, self.kd = w * w, 2.0 * zeta * w
        self._settings.fl_omega, self._settings.fl_zeta = w, zeta

    def law(self, q, qd, q_d, qd_d, qdd_d) -> np.ndarray:
        """The drive forces that give the rigid mechanism s'' = s_d'' - kp (s - s_d) - kd (s' - s_d')."""
        return np.array(self._buffers.fl_law(q, qd, self._reference_row(q_d, qd_d, qdd_d), self.kp, self.kd))


_CLASSES = {c.kind: c for c in (FeedforwardOnly, RigidComputedTorque, NonlinearController, NlcPaperObserver,
                                NlcMomentumObserver)}


def _register_nlc_kf() -> None:
    """nlc-kf (control/nlc_kf.py) builds on nlc-mdob's class, and lq-kf (control/lq_kf.py) on nlc-kf's
    filter, so they register after it."""
    from .lq_kf import LqKalman
    from .nlc_kf import NlcKalman

    _CLASSES[NlcKalman.kind] = NlcKalman
    _CLASSES[LqKalman.kind] = LqKalman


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


def controller_blobs(params: dict, *, model: RobotModel | None = None, cache=True) -> dict[str, bytes]:
    """The blob of every kind the kernel's controller block runs, for ``params`` (a native
    Controller FMU's resources).

    Built with ``measurement = sensors``: each carries the estimator's
    sections as well and serves both measurement modes.
    """
    model = model or RobotModel(params)
    return {kind: build_controller({**params, "controller": kind, "measurement": "sensors"}, model=model,
                                   cache=cache).block.blob for kind in KIND_CODES}
