"""The sampled controllers: ff, fl, nlc, nlc-dob, nlc-mdob.

Each runs at its sample time h on the measured full coordinates q, q' and
holds its output until the next sample (zero-order hold). One sign
convention throughout: e = q - q_d.

- ``ff``: the hold-aware flexible feedforward alone (open loop).
- ``fl``: the earlier feedback-linearization controller, read here as
  computed torque on the actuated coordinates with the rigid model and the
  rigid feedforward (qe_d = 0).
- ``nlc``: eq. (5) with q_d'' included:
  u = B_u^+ (M (q_d'' - K_P e - K_D e') - f), B_u^+ the left inverse.
- ``nlc-dob``: eq. (13)-(15), the same law minus the paper's observer estimate.
- ``nlc-mdob``: the same law with a momentum observer on every independent
  coordinate (model/observers.py) whose estimate enters the law as a known
  force, and the desired configuration re-solved so that the link, deflected
  by the estimated load, still puts the EE on the path.

The feedforward of every model-based controller is hold-aware: the law adds
the difference between the mean of u_ff over the coming sample and u_ff at
the sample instant, so along q_d it applies exactly what the open-loop
feedforward would.
"""
from __future__ import annotations

import numpy as np

from ..errors import UserError
from ..model.robot import DynamicsBuffers, RobotModel
from .feedforward import FeedforwardTable, feedforward
from .linalg import solve2
from .observers import MomentumObserver, PaperObserver
from .trajectory import Trajectory, TrajectoryParameters

KINDS = ("ff", "fl", "nlc", "nlc-dob", "nlc-mdob")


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

    def _setup_hold(self, table: FeedforwardTable) -> None:
        self.table = table
        means = table.hold_means(self.h)
        per = int(round(self.h / table.dt))
        at_samples = table.u[: len(means) * per : per]
        self._hold_means = means
        self._hold_correction = means - at_samples

    def sample_index(self, t: float) -> int:
        return int(round(t / self.h))

    def hold_correction(self, k: int) -> np.ndarray:
        return self._hold_correction[k] if k < len(self._hold_correction) else np.zeros(2)

    def desired(self, t: float) -> tuple[float, float, float]:
        """x_ee_d, y_ee_d, strain_d at t (the path and the flexible feedforward's strain).

        Looked up in the feedforward table, which holds the path on its grid
        (and its end point beyond); off the grid the path is evaluated.
        """
        table = self.flexible
        x = (t - table.t[0]) / table.dt
        k = int(round(x))
        if k >= len(table.t) - 1 or (k >= 0 and abs(x - k) < 1e-9):
            k = min(k, len(table.t) - 1)
            return float(table.r[k, 0]), float(table.r[k, 1]), float(table.strain[k])
        pos = self.traj.evaluate(t)[0]
        return float(pos[0]), float(pos[1]), float(table.strain[table.index(t)])

    def update(self, t: float, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def get_state(self) -> dict:
        return {"u": self.u.copy(), "d_hat": self.d_hat.copy()}

    def set_state(self, state: dict) -> None:
        self.u = np.array(state["u"], float)
        self.d_hat = np.array(state["d_hat"], float)


class FeedforwardOnly(SampledController):
    kind = "ff"

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._setup_hold(self.flexible)

    def update(self, t, q, qd):
        k = self.sample_index(t)
        self.u = self._hold_means[min(k, len(self._hold_means) - 1)].copy()
        return self.u


class NonlinearController(SampledController):
    """Eq. (5): u = B_u^+ (M (q_d'' - K_P e - K_D e') - f) (+ the hold correction)."""

    kind = "nlc"

    def __init__(self, model, traj, params, **kwargs):
        super().__init__(model, traj, params, **kwargs)
        self._setup_hold(self.flexible)
        nq = model.nq
        self.K_P = matrix_parameter(params, "KP", nq, nq)
        self.K_D = matrix_parameter(params, "KD", nq, nq)

    def reference(self, t: float, q, qd):
        """q_d, q_d', q_d'' at the sample (the flexible feedforward)."""
        q_d, qd_d, qdd_d, _ = self.table.sample(t)
        return q_d, qd_d, qdd_d

    def law(self, q, qd, q_d, qd_d, qdd_d, d_full=None, dynamics=None) -> np.ndarray:
        """Eq. (5) at (q, qd); ``dynamics`` = (M, f, B_u) at (q, qd) if the caller has them."""
        M, f, Bu = dynamics if dynamics is not None else self._buffers.reduced(q, qd)
        e, ed = q - q_d, qd - qd_d
        rhs = M @ (qdd_d - self.K_P @ e - self.K_D @ ed) - f
        if d_full is not None:
            rhs = rhs - d_full
        # left inverse (B_u^T B_u)^-1 B_u^T: B_u has full column rank
        return solve2(Bu.T @ Bu, Bu.T @ rhs)

    def update(self, t, q, qd):
        k = self.sample_index(t)
        q_d, qd_d, qdd_d = self.reference(t, q, qd)
        self.u = self.law(q, qd, q_d, qd_d, qdd_d) + self.hold_correction(k)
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
        k = self.sample_index(t)
        q_d, qd_d, qdd_d = self.reference(t, q, qd)
        u = self.law(q, qd, q_d, qd_d, qdd_d) + self.hold_correction(k)
        self.u = u - self.observer.d_hat
        self.d_hat = self.observer.d_hat.copy()
        # eq. (15) advanced over the sample that starts now
        self.observer.update(self._buffers.M, (qd - qd_d)[:2])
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
        self.d_load = np.zeros(2 + model.n)
        self._Kee_inv = np.linalg.inv(model.link.Kee)

    def estimated_ee_force(self, q) -> np.ndarray:
        """The EE force that would explain the estimate (no friction assumed): least squares."""
        _, J, _ = self.model.ee(q)
        T = self.observer.coordinate_map(self.model.constraint(q)[1])
        JT = (J @ T).T  # independent generalized force per EE force
        return np.linalg.lstsq(JT, self.observer.d_hat, rcond=None)[0]

    def reference(self, t, q, qd):
        """q_d, q_d', q_d'' re-solved for the filtered load estimate ``d_load``."""
        q_d, qd_d, qdd_d, _ = self.table.sample(t)
        d = self.d_load
        if not np.any(d[2:]):
            return q_d, qd_d, qdd_d
        # The link deflects under the modal part of the load; move the rigid
        # configuration so that the deflected EE stays on the path.
        qe = q_d[4:] + self._Kee_inv @ d[2:]
        pos, vel, acc, _, _ = self.traj.evaluate(t)
        Q = self.observer.generalized_force(d)
        q_r, qd_r, qdd_r, _ = self._buffers.servo(qe, qd_d[4:], pos, vel, acc, Q)
        qdd_r = qdd_r.copy()
        qdd_r[4:] = qdd_d[4:]
        return q_r.copy(), qd_r.copy(), qdd_r

    def update(self, t, q, qd):
        k = self.sample_index(t)
        M, f, Bu = (a.copy() for a in self._buffers.reduced(q, qd))
        C = self._buffers.constraint(q, qd)[1].copy()
        self.observer.update(q, qd, self.u if k > 0 else None, M, C)
        self.d_load = self.d_load + self._load_gain * (self.observer.d_hat - self.d_load)
        q_d, qd_d, qdd_d = self.reference(t, q, qd)
        d = self.observer.d_hat
        d_full = self._constrained(M, C, self.observer.generalized_force(d)) if np.any(d) else None
        self.u = self.law(q, qd, q_d, qd_d, qdd_d, d_full=d_full, dynamics=(M, f, Bu)) + self.hold_correction(k)
        self.d_hat = d[:2].copy()
        self.observer.commit(q, qd, self.u)
        return self.u

    @staticmethod
    def _constrained(M, C, Q):
        """The applied force Q as it enters eq. (4): M q'' = f + B_u u + P Q (lambda eliminated)."""
        X = np.linalg.solve(M, np.column_stack([Q, C.T]))
        lam = solve2(C @ X[:, 1:], -C @ X[:, 0])
        return Q + C.T @ lam

    def get_state(self):
        return {**super().get_state(), "d_load": self.d_load.copy(),
                **{f"obs_{k}": v for k, v in self.observer.get_state().items()}}

    def set_state(self, state):
        super().set_state(state)
        self.d_load = np.array(state["d_load"], float)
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

    def update(self, t, q, qd):
        k = self.sample_index(t)
        q_d, qd_d, qdd_d, _ = self.rigid.sample(t)
        a = qdd_d[:2] - self.kp * (q[:2] - q_d[:2]) - self.kd * (qd[:2] - qd_d[:2])
        self.u = rigid_drive_forces(self.model, q, qd, a) + self.hold_correction(k)
        return self.u


def rigid_drive_forces(model: RobotModel, q, qd, s_acc) -> np.ndarray:
    """Drive forces giving the rigid mechanism the cart accelerations ``s_acc``."""
    qr, qdr = np.array(q, float), np.array(qd, float)
    qr[4:] = 0.0
    qdr[4:] = 0.0
    M, fp = model.mass_force(qr, qdr)
    _, C, gamma = model.constraint(qr, qdr)
    # unknowns [alpha'' (2), u (2), lambda (2)]
    K = np.zeros((6, 6))
    rhs = np.zeros(6)
    K[:4, :2] = M[:4, 2:4]
    K[0, 2] = K[1, 3] = -1.0
    K[:4, 4:] = -C[:, :4].T
    rhs[:4] = fp[:4] - M[:4, :2] @ s_acc
    K[4:, :2] = C[:, 2:4]
    rhs[4:] = gamma - C[:, :2] @ s_acc
    return np.linalg.solve(K, rhs)[2:4]


_CLASSES = {c.kind: c for c in (FeedforwardOnly, RigidComputedTorque, NonlinearController, NlcPaperObserver,
                                NlcMomentumObserver)}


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
