"""Feedforward from the desired EE trajectory: q_d, q_d', q_d'', u_ff, strain_d.

The flexible inversion uses servo-constraints: the EE is forced onto the
desired path, r_ee(q) = y_d(t), next to the loop closure. The two drive
forces then follow algebraically from the elastic state, and what is left is
the internal dynamics of the elastic coordinates, driven by the path.

The linearized EE output is non-minimum phase (a real transmission zero pair
at about -83 / +90 rad/s for n = 1, see ``flexlambda model --json``): the
internal dynamics are a saddle, and integrating them forward from rest
diverges. The stable inversion (Chen & Paden; for this robot Seifried et al.)
solves them as a boundary value problem instead: at the start the elastic
state lies on the unstable manifold of the resting equilibrium, at the end on
the stable one. The solution starts to move before the EE does
(pre-actuation) and decays like exp(-90 (t_m - t)) backwards in time, so it
fits into [0, t_m) to ~1e-8 of its size; after the motion it settles like
exp(-83 t) (post-actuation).

A sampled controller holds its output over each sample. Holding u_ff(t_k)
lags the continuous feedforward by half a sample; the hold-aware feedforward
holds the mean of u_ff over the sample instead, which transfers the same
impulse and keeps the sampled open loop on the path to second order in h.
"""
from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..model.beam import CODE as MODAL_REDUCTION_CODE
from ..model.robot import RobotModel
from ..cache import cached_arrays, user_cache_file
from .trajectory import Trajectory

# Part of the cache key: the code of the modal reduction. Its output's last bits vary with the BLAS
# (threads, CPU), so the key names the code and the parameters, not those bits: a table computed
# from the same parameters by the same code fits on any machine (the one a build ships too).
_MODEL_CODE = hashlib.sha256(MODAL_REDUCTION_CODE).hexdigest()


@dataclass
class FeedforwardTable:
    """The desired motion on a fine, uniform time grid."""

    t: np.ndarray
    q: np.ndarray  # (len(t), nq)
    qd: np.ndarray
    qdd: np.ndarray
    u: np.ndarray  # (len(t), 2) drive forces
    r: np.ndarray  # (len(t), 2) EE position (the path)
    strain: np.ndarray

    @property
    def dt(self) -> float:
        return float(self.t[1] - self.t[0])

    def index(self, t: float) -> int:
        """The grid index of time t (t must lie on the grid)."""
        k = int(round((t - self.t[0]) / self.dt))
        return min(max(k, 0), len(self.t) - 1)

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """q_d, q_d', q_d'', u_ff at t (linear interpolation between grid points; held outside)."""
        x = (t - self.t[0]) / self.dt
        k = int(round(x))
        if abs(x - k) < 1e-9 and 0 <= k < len(self.t):  # on the grid (every sample instant is)
            return self.q[k], self.qd[k], self.qdd[k], self.u[k]
        k = int(np.floor(x))
        if k < 0:
            k, w = 0, 0.0
        elif k >= len(self.t) - 1:
            k, w = len(self.t) - 2, 1.0
        else:
            w = x - k
        lerp = lambda a: a[k] + w * (a[k + 1] - a[k])  # noqa: E731
        return lerp(self.q), lerp(self.qd), lerp(self.qdd), lerp(self.u)

    def hold_means(self, h: float) -> np.ndarray:
        """Mean of u_ff over each hold interval [k h, (k+1) h): one row per sample.

        Simpson's rule on the fine grid (the grid must divide h into an even
        number of intervals).
        """
        per = int(round(h / self.dt))
        if per < 2 or per % 2 or abs(per * self.dt - h) > 1e-12 * max(1.0, h):
            raise ValueError(f"the feedforward grid ({self.dt:g} s) must split the sample {h:g} s evenly")
        n = (len(self.t) - 1) // per
        weights = np.ones(per + 1)
        weights[1:-1:2], weights[2:-1:2] = 4.0, 2.0
        weights /= weights.sum()
        blocks = np.stack([self.u[k * per:k * per + per + 1] for k in range(n)])
        return np.einsum("kij,i->kj", blocks, weights)


def _servo_rows(model: RobotModel, traj: Trajectory, t: np.ndarray, qe: np.ndarray, qed: np.ndarray):
    pos, vel, acc, _, _ = traj.evaluate(t)
    q, qd, qdd, u = model.servo_batch(qe, qed, pos, vel, acc)
    return q, qd, qdd, u, pos


def internal_dynamics_matrix(model: RobotModel, point, eps: float = 1e-7) -> np.ndarray:
    """Linearization of the internal (zero) dynamics with the EE held at ``point``."""
    n = model.n
    zero2 = np.zeros(2)

    def rhs(z):
        _, _, qdd, _ = model.servo(z[:n], z[n:], point, zero2, zero2)
        return np.concatenate([z[n:], qdd[4:]])

    A = np.zeros((2 * n, 2 * n))
    for i in range(2 * n):
        dz = np.zeros(2 * n)
        dz[i] = eps
        A[:, i] = (rhs(dz) - rhs(-dz)) / (2 * eps)
    return A


def _left_eigvecs(A: np.ndarray, stable: bool) -> np.ndarray:
    """Rows spanning the left eigenvectors of A's stable (or unstable) eigenvalues, made real."""
    from scipy.linalg import eig  # here: only a cache miss computes a feedforward (see feedforward)

    w, vl = eig(A, left=True, right=False)
    pick = w.real < 0 if stable else w.real > 0
    rows = []
    for lam, v in zip(w[pick], vl[:, pick].T):
        if abs(lam.imag) > 1e-12:
            if lam.imag > 0:  # a conjugate pair gives two real conditions
                rows += [v.real, v.imag]
        else:
            rows.append(v.real)
    return np.array(rows).reshape(-1, A.shape[0])


def flexible_feedforward(model: RobotModel, traj: Trajectory, t_stop: float, *, grid: float = 1e-4,
                         tol: float = 1e-9) -> FeedforwardTable:
    """Stable inversion of the flexible model along the path on [0, t_stop]."""
    # Imported here, not with the module: only a cache miss runs this, and scipy.integrate
    # (with the scipy.optimize and scipy.sparse it pulls in) is most of an FMU's load time.
    from scipy.integrate import solve_bvp

    n = model.n
    start, end = traj.start, traj.end
    cond_start = _left_eigvecs(internal_dynamics_matrix(model, start), stable=True)
    cond_end = _left_eigvecs(internal_dynamics_matrix(model, end), stable=False)
    if cond_start.shape[0] + cond_end.shape[0] != 2 * n:
        raise ValueError("the internal dynamics have eigenvalues on the imaginary axis: no stable inversion")

    def fun(t, z):
        _, _, qdd, _, _ = _servo_rows(model, traj, t, z[:n].T, z[n:].T)
        return np.vstack([z[n:], qdd[:, 4:].T])

    def bc(za, zb):
        return np.concatenate([cond_start @ za, cond_end @ zb])

    mesh = np.linspace(0.0, t_stop, int(round(t_stop / 2e-3)) + 1)
    sol = solve_bvp(fun, bc, mesh, np.zeros((2 * n, mesh.size)), tol=tol, max_nodes=200000)
    if not sol.success:
        raise RuntimeError(f"stable inversion did not converge: {sol.message}")
    t = np.linspace(0.0, t_stop, int(round(t_stop / grid)) + 1)
    z = sol.sol(t)
    q, qd, qdd, u, pos = _servo_rows(model, traj, t, z[:n].T, z[n:].T)
    strain = q[:, 4:] @ model.link.strain_gauge
    return FeedforwardTable(t, q, qd, qdd, u, pos, strain)


def rigid_feedforward(model: RobotModel, traj: Trajectory, t_stop: float, *, grid: float = 1e-4
                      ) -> FeedforwardTable:
    """Rigid inverse kinematics and dynamics (qe_d = 0): the baseline for ``fl``."""
    t = np.linspace(0.0, t_stop, int(round(t_stop / grid)) + 1)
    zeros = np.zeros((len(t), model.n))
    q, qd, _, _, pos = _servo_rows(model, traj, t, zeros, zeros)
    qdd = np.empty_like(q)
    u = np.empty((len(t), 2))
    pos_, vel, acc, _, _ = traj.evaluate(t)
    for i in range(len(t)):
        qdd[i], u[i] = rigid_inverse_dynamics(model, q[i], qd[i], acc[i])
    return FeedforwardTable(t, q, qd, qdd, u, pos, np.zeros(len(t)))


def rigid_inverse_dynamics(model: RobotModel, q, qd, ee_acc):
    """q'' and drive forces of the rigid mechanism moving its EE with ``ee_acc``.

    Only the rigid coordinates (s1, s2, alpha1, alpha2) are used, qe = 0.
    """
    nq = model.nq
    qr, qdr = np.array(q, float), np.array(qd, float)
    qr[4:] = 0.0
    qdr[4:] = 0.0
    M, fp = model.mass_force(qr, qdr)
    _, C, gamma = model.constraint(qr, qdr)
    r, J, Jd = model.ee(qr, qdr)
    # unknowns [qdd_r (4), u (2), lambda (2)]
    K = np.zeros((8, 8))
    rhs = np.zeros(8)
    K[:4, :4] = M[:4, :4]
    K[0, 4] = K[1, 5] = -1.0
    K[:4, 6:] = -C[:, :4].T
    rhs[:4] = fp[:4] - 0.0  # f' of the rigid rows (elastic terms vanish at qe = 0)
    K[4:6, :4] = C[:, :4]
    rhs[4:6] = gamma
    K[6:8, :4] = J[:, :4]
    rhs[6:8] = np.asarray(ee_acc) - Jd
    sol = np.linalg.solve(K, rhs)
    qdd = np.zeros(nq)
    qdd[:4] = sol[:4]
    return qdd, sol[4:6]


# -- caching --------------------------------------------------------------------

def cache_key(kind: str, model: RobotModel, traj: Trajectory, t_stop: float, grid: float) -> str:
    p = traj.parameters
    payload = {"kind": kind, "version": 3, "robot": {k: model.params[k] for k in sorted(model.params)},
               "model_code": _MODEL_CODE,
               "n": model.n, "traj": [p.x_start, p.y_start, p.x_end, p.y_end, p.t_m, p.T],
               "t_stop": t_stop, "grid": grid}
    return hashlib.sha256(json.dumps(payload, sort_keys=True, default=float).encode()).hexdigest()[:20]


def feedforward(model: RobotModel, traj: Trajectory, t_stop: float, *, kind: str = "flexible",
                grid: float = 1e-4, cache: Path | None | bool = True) -> FeedforwardTable:
    """The flexible or rigid feedforward, loaded from the cache when one fits."""
    key = cache_key(kind, model, traj, t_stop, grid)
    name = f"feedforward-{kind}-{key}.npz"
    path = user_cache_file(name) if cache is True else (Path(cache) / name if cache else None)
    build = flexible_feedforward if kind == "flexible" else rigid_feedforward
    arrays = cached_arrays(path, lambda: build(model, traj, t_stop, grid=grid).__dict__)
    return FeedforwardTable(**arrays)
