"""The flexible lambda robot: kinematics and dynamics, eq. (1)-(4) of the paper.

Coordinates q = [s1, s2, alpha1, alpha2, qe_1..qe_n]: the cart positions, the
angles of the long link's chord and of the short link from the +x rail
direction, and the amplitudes of the long link's modes (tip-normalized, see
model/beam.py). The mechanism closes through the mid joint: c(q) = 0 (eq. 2).

The numbers are computed by the compiled kernel (model/kernel/robot_kernel.c);
this class builds its parameter vector from a parameter set and gives the
kernel a numpy face. The closed-form terms are derived in docs/model.md.
"""
from __future__ import annotations

import numpy as np

from . import native
from .beam import ModalLink, Strip, reduce_link

# Offsets of the kernel's parameter vector (must match robot_kernel.c).
_OFF_S1 = 16


class RobotModel:
    """Kinematics and dynamics of the robot for one parameter set."""

    def __init__(self, params: dict, n_modes: int | None = None, n_elements: int | None = None):
        self.params = dict(params)
        self.n = int(n_modes if n_modes is not None else params["n_modes"])
        self.n_elements = int(n_elements if n_elements is not None else params["n_elements"])
        lib = native.load()
        self._lib = lib
        nmax = lib.lr_nmax()
        if not 1 <= self.n <= nmax:
            raise ValueError(f"n_modes must be between 1 and {nmax}, got {self.n}")
        self.nq = 4 + self.n
        self.strip = Strip.from_parameters(params)
        self.link: ModalLink = reduce_link(self.strip, self.n_elements, self.n, params["zeta"],
                                           params["xi_gauge"])
        self.p = self._parameter_vector(nmax, lib.lr_nparam())
        self._pa = native.address(self.p)
        self._io = _Buffers(self.nq)

    def _parameter_vector(self, nmax: int, size: int) -> np.ndarray:
        prm, link, n = self.params, self.link, self.n
        m2, L2 = prm["m_short"], prm["L2"]
        p = np.zeros(size)
        p[:12] = [n, prm["m_cart1"], prm["m_cart2"], prm["L1"], prm["xi_mid"], L2, m2,
                  m2 * L2**2 / 3.0, prm["g_y"], link.mass, link.c0, link.I0]
        o = _OFF_S1
        for k, vec in enumerate((link.S1, link.S2, link.phi_tip, link.strain_gauge)):
            p[o + k * nmax:o + k * nmax + n] = vec
        o += 4 * nmax
        for k, mat in enumerate((link.Mee, link.Kee, link.Dee)):
            block = np.zeros((nmax, nmax))
            block[:n, :n] = mat
            p[o + k * nmax**2:o + (k + 1) * nmax**2] = block.ravel()
        return p

    def with_stiffness_factor(self, factor: float) -> "RobotModel":
        """The same robot with a strip ``factor`` times stiffer (a check of the kinematics)."""
        prm = dict(self.params, E=self.params["E"] * factor)
        return RobotModel(prm, self.n, self.n_elements)

    # -- kinematics ---------------------------------------------------------
    def assemble(self, s1: float, s2: float) -> tuple[float, float]:
        """alpha1, alpha2 closing the loop for the carts at s1, s2 (branch below the rails)."""
        out = np.empty(2)
        if self._lib.lr_assemble(self._pa, float(s1), float(s2), out.ctypes.data):
            raise ValueError(f"the mechanism cannot close for s1={s1}, s2={s2}")
        return float(out[0]), float(out[1])

    def constraint(self, q, qd=None):
        """c(q), its Jacobian C (2 x nq) and gamma = -(dC/dt) qd."""
        io = self._io
        self._lib.lr_constraint(self._pa, io.put_q(q), io.put_qd(qd), *io.at("c", "C", "g"))
        return io.get("c", "C", "g")

    def ee(self, q, qd=None):
        """EE position r (2), Jacobian J = dr/dq (2 x nq), and (dJ/dt) qd (2)."""
        io = self._io
        self._lib.lr_ee(self._pa, io.put_q(q), io.put_qd(qd), *io.at("r", "J", "jd"))
        return io.get("r", "J", "jd")

    def rigid_ee(self, s1, s2) -> np.ndarray:
        """(N x 2) EE positions of the rigid mechanism (qe = 0) with the carts at s1, s2 (:meth:`assemble`,
        then :meth:`ee`, in one kernel call)."""
        s1, s2 = np.ascontiguousarray(s1, float), np.ascontiguousarray(s2, float)
        out = np.empty((len(s1), 2))
        failed = self._lib.lr_rigid_ee_batch(self._pa, len(s1), s1.ctypes.data, s2.ctypes.data, out.ctypes.data)
        if failed:
            k = -failed - 1
            raise ValueError(f"the mechanism cannot close for s1={s1[k]}, s2={s2[k]}")
        return out

    def true_disturbance(self, q, F, f_ee) -> np.ndarray:
        """(N x (2 + n)) the cart forces F and the EE forces f_ee (N x 2 each) at the configurations q
        (N x nq) as the generalized force on the independent coordinates [s1, s2, qe]: T^T (B F + J^T f_ee),
        T = dq/dp (one kernel call, lr_true_disturbance_batch)."""
        q, F, f_ee = (np.ascontiguousarray(a, float) for a in (q, F, f_ee))
        out = np.empty((len(q), 2 + self.n))
        self._batch_call("lr_true_disturbance_batch", q, F, f_ee, out)
        return out

    def actuated_disturbance(self, x, F, f_ee) -> np.ndarray:
        """(N x 2) what the cart forces F and EE forces f_ee (N x 2 each) add to eq. (10) at the states
        x = [q, qd] (N x 2 nq), projected on the drives as eq. (12) does: M (q''(with) - q''(without))
        through (B_u^T B_u)^-1 B_u^T (one kernel call, lr_actuated_disturbance_batch)."""
        x, F, f_ee = (np.ascontiguousarray(a, float) for a in (x, F, f_ee))
        out = np.empty((len(x), 2))
        self._batch_call("lr_actuated_disturbance_batch", x, F, f_ee, out)
        return out

    def _batch_call(self, name: str, rows: np.ndarray, F: np.ndarray, f_ee: np.ndarray, out: np.ndarray) -> None:
        if not len(rows) == len(F) == len(f_ee):
            raise ValueError(f"{name}: {len(rows)} states, {len(F)} cart forces, {len(f_ee)} EE forces")
        failed = getattr(self._lib, name)(self._pa, len(rows), rows.ctypes.data, F.ctypes.data, f_ee.ctypes.data,
                                          out.ctypes.data)
        if failed:
            raise ValueError(f"singular configuration at row {-failed - 1}")

    def strain(self, q) -> float:
        q = np.ascontiguousarray(q, float)
        return float(self._lib.lr_strain(self._pa, q.ctypes.data))

    def rigid_inverse_kinematics(self, x_ee: float, y_ee: float) -> np.ndarray:
        """q of the rigid mechanism (qe = 0) with the EE at (x_ee, y_ee)."""
        q, _, _, _ = self.servo(np.zeros(self.n), np.zeros(self.n), [x_ee, y_ee], [0, 0], [0, 0])
        return q

    # -- dynamics -------------------------------------------------------------
    def mass_force(self, q, qd):
        """M(q) and f'(q, qd) of eq. (1)."""
        io = self._io
        self._lib.lr_mass_force(self._pa, io.put_q(q), io.put_qd(qd), *io.at("M", "f"))
        return io.get("M", "f")

    def reduced(self, q, qd, with_multipliers: bool = False):
        """M, f, B_u of eq. (4), lambda = lambda_q + lambda_u u eliminated (eq. 3)."""
        io = self._io
        if self._lib.lr_reduced(self._pa, io.put_q(q), io.put_qd(qd), *io.at("M", "f", "Bu", "lq", "lu")):
            raise ValueError("singular configuration")
        return io.get("M", "f", "Bu", "lq", "lu") if with_multipliers else io.get("M", "f", "Bu")

    def accel(self, q, qd, Q=None):
        """q'' under applied generalized forces Q besides f' (constraint forces included)."""
        io = self._io
        if self._lib.lr_accel(self._pa, io.put_q(q), io.put_qd(qd), io.put_Q(Q), *io.at("qdd", "lam")):
            raise ValueError("singular configuration")
        return io.get("qdd")[0]

    def applied_forces(self, q, u=(0.0, 0.0), f_ee=(0.0, 0.0)):
        """Generalized force of cart forces u (drive + friction) and an EE force: B u + J^T f_ee."""
        _, J, _ = self.ee(q)
        Q = J.T @ np.asarray(f_ee, float)
        Q[:2] += u
        return Q

    def energy(self, q, qd) -> float:
        """Kinetic + elastic energy (+ in-plane gravity potential)."""
        M, _ = self.mass_force(q, qd)
        qe = np.asarray(q[4:])
        energy = 0.5 * qd @ M @ qd + 0.5 * qe @ self.link.Kee @ qe
        gy = self.params["g_y"]
        if gy:
            link, prm = self.link, self.params
            ca, sa = np.cos(q[2]), np.sin(q[2])
            y_link = link.c0 * sa + (link.S1 @ qe) * ca  # int y dm of the long link
            y_short = prm["m_short"] * 0.5 * prm["L2"] * np.sin(q[3])
            energy -= gy * (y_link + y_short)
        return float(energy)

    # -- independent coordinates (the plant's state) ------------------------------
    @property
    def state_size(self) -> int:
        return 2 * (2 + self.n)

    def state_from(self, q, qd) -> np.ndarray:
        """The independent state x = [s1, s2, qe, s1', s2', qe'] of a full (q, qd)."""
        q, qd = np.asarray(q, float), np.asarray(qd, float)
        return np.concatenate([q[:2], q[4:], qd[:2], qd[4:]])

    def expand(self, x):
        """q, qd of the independent state x (loop closed in closed form)."""
        x = np.ascontiguousarray(x, float)
        q, qd = np.empty(self.nq), np.empty(self.nq)
        if self._lib.lr_expand(self._pa, x.ctypes.data, q.ctypes.data, qd.ctypes.data):
            raise ValueError("the mechanism cannot close")
        return q, qd

    def state_derivative(self, x, F=(0.0, 0.0), f_ee=(0.0, 0.0)) -> np.ndarray:
        """dx/dt under cart forces F (drive + friction) and an EE force f_ee."""
        x = np.ascontiguousarray(x, float)
        F, f_ee = np.ascontiguousarray(F, float), np.ascontiguousarray(f_ee, float)
        dx = np.empty(self.state_size)
        if self._lib.lr_plant_rhs(self._pa, x.ctypes.data, F.ctypes.data, f_ee.ctypes.data, dx.ctypes.data):
            raise ValueError("the mechanism cannot close")
        return dx

    # -- output inversion -------------------------------------------------------
    def servo(self, qe, qed, yd, yd_d, yd_dd, Q_ext=None):
        """Configuration, rates, accelerations and drive forces that put the EE on
        (yd, yd_d, yd_dd) for the given elastic state (servo-constraints), with
        an optional applied generalized force ``Q_ext`` (a disturbance to carry)."""
        qe, qed = np.ascontiguousarray(qe, float), np.ascontiguousarray(qed, float)
        yd, yd_d, yd_dd = (np.ascontiguousarray(v, float) for v in (yd, yd_d, yd_dd))
        q, qd, qdd, u = np.empty(self.nq), np.empty(self.nq), np.empty(self.nq), np.empty(2)
        Qa = None if Q_ext is None else np.ascontiguousarray(Q_ext, float)
        code = self._lib.lr_servo(self._pa, qe.ctypes.data, qed.ctypes.data, yd.ctypes.data,
                                  yd_d.ctypes.data, yd_dd.ctypes.data, None if Qa is None else Qa.ctypes.data,
                                  q.ctypes.data, qd.ctypes.data, qdd.ctypes.data, u.ctypes.data)
        if code:
            raise ValueError(f"EE position {tuple(yd)} is out of reach (code {code})")
        return q, qd, qdd, u

    def servo_batch(self, qe, qed, yd, yd_d, yd_dd):
        """:meth:`servo` at many points at once: inputs have one row per point."""
        qe, qed = (np.ascontiguousarray(np.reshape(v, (-1, self.n)), float) for v in (qe, qed))
        yd, yd_d, yd_dd = (np.ascontiguousarray(np.reshape(v, (-1, 2)), float) for v in (yd, yd_d, yd_dd))
        N = qe.shape[0]
        q, qd, qdd = (np.empty((N, self.nq)) for _ in range(3))
        u = np.empty((N, 2))
        code = self._lib.lr_servo_batch(self._pa, N, qe.ctypes.data, qed.ctypes.data, yd.ctypes.data,
                                        yd_d.ctypes.data, yd_dd.ctypes.data, q.ctypes.data, qd.ctypes.data,
                                        qdd.ctypes.data, u.ctypes.data)
        if code:
            k = -code - 1
            raise ValueError(f"EE position {tuple(yd[k])} is out of reach")
        return q, qd, qdd, u


class DynamicsBuffers:
    """Allocation-free evaluation of eq. (4) for loops that run every sample.

    The arrays it returns are its own buffers, overwritten by the next call:
    copy what you keep.
    """

    def __init__(self, model: RobotModel):
        nq = model.nq
        self.model = model
        # q and qd side by side: the control laws take the state x = [q, qd] as one array
        self.x = np.zeros(2 * nq)
        self.q, self.qd, self.Q = self.x[:nq], self.x[nq:], np.zeros(nq)
        self.M, self.f, self.Bu = np.zeros((nq, nq)), np.zeros(nq), np.zeros((nq, 2))
        self.lam_q, self.lam_u = np.zeros(2), np.zeros((2, 2))
        self.qdd, self.lam = np.zeros(nq), np.zeros(2)
        a = native.address
        self._reduced_args = (model._pa, a(self.q), a(self.qd), a(self.M), a(self.f), a(self.Bu),
                              a(self.lam_q), a(self.lam_u))
        self._accel_args = (model._pa, a(self.q), a(self.qd), a(self.Q), a(self.qdd), a(self.lam))
        self._reduced_fn = model._lib.lr_reduced
        self._accel_fn = model._lib.lr_accel
        # constraint and servo inversion
        self.c, self.C, self.gamma = np.zeros(2), np.zeros((2, nq)), np.zeros(2)
        self._constraint_args = (model._pa, a(self.q), a(self.qd), a(self.c), a(self.C), a(self.gamma))
        self._constraint_fn = model._lib.lr_constraint
        n = model.n
        self.qe, self.qed, self.Qext = np.zeros(n), np.zeros(n), np.zeros(nq)
        self.yd, self.yd_d, self.yd_dd = np.zeros(2), np.zeros(2), np.zeros(2)
        self.q_s, self.qd_s, self.qdd_s, self.u_s = np.zeros(nq), np.zeros(nq), np.zeros(nq), np.zeros(2)
        self._servo_args = (model._pa, a(self.qe), a(self.qed), a(self.yd), a(self.yd_d), a(self.yd_dd),
                            a(self.Qext), a(self.q_s), a(self.qd_s), a(self.qdd_s), a(self.u_s))
        self._servo_fn = model._lib.lr_servo
        # control laws: u (2), then what the paper's observer needs (M_a row by row, e_a')
        self.law_out = np.zeros(8)
        self._pa, self._xa, self._Qa = model._pa, a(self.x), a(self.Q)
        self._out_a = a(self.law_out)
        self._nlc_fn = model._lib.lr_nlc_law
        self._nlc_dob_fn = model._lib.lr_nlc_dob_law
        self._fl_fn = model._lib.lr_fl_law
        # nlc-mdob: the momentum observer's step and the reference re-solved for the load
        self._correct_fn = model._lib.lr_momentum_correct
        self._commit_fn = model._lib.lr_momentum_commit
        self._load_reference_fn = model._lib.lr_load_reference
        self.load_row = np.zeros(3 * nq)
        self._load_row_a = a(self.load_row)

    def reduced(self, q, qd):
        """M, f, B_u at (q, qd)."""
        self.q[:] = q
        self.qd[:] = qd
        if self._reduced_fn(*self._reduced_args):
            raise ValueError("singular configuration")
        return self.M, self.f, self.Bu

    def constraint(self, q, qd):
        """c, C, gamma at (q, qd)."""
        self.q[:] = q
        self.qd[:] = qd
        self._constraint_fn(*self._constraint_args)
        return self.c, self.C, self.gamma

    def servo(self, qe, qed, yd, yd_d, yd_dd, Q_ext):
        """RobotModel.servo with an applied force, into this object's buffers."""
        self.qe[:] = qe
        self.qed[:] = qed
        self.yd[:] = yd
        self.yd_d[:] = yd_d
        self.yd_dd[:] = yd_dd
        self.Qext[:] = Q_ext
        if self._servo_fn(*self._servo_args):
            raise ValueError(f"EE position {tuple(yd)} is out of reach")
        return self.q_s, self.qd_s, self.qdd_s, self.u_s

    def accel(self, q, qd, Q):
        """q'' under the applied generalized force Q."""
        self.q[:] = q
        self.qd[:] = qd
        self.Q[:] = Q
        if self._accel_fn(*self._accel_args):
            raise ValueError("singular configuration")
        return self.qdd

    def nlc_law(self, q, qd, ref: int, gains: int, Q=None, Q_address: int | None = None) -> list[float]:
        """Eq. (5) in the kernel (lr_nlc_law): [u1, u2, M_a (4, row by row), e_a' (2)] as floats.

        ``ref`` is the address of [q_d, q_d', q_d''] (3 nq contiguous floats),
        ``gains`` that of [K_P, K_D] (2 nq x nq, C-contiguous); ``Q`` a known
        applied generalized force (nq) or None, or ``Q_address`` the address
        of one the caller keeps.
        """
        self.q[:] = q
        self.qd[:] = qd
        if Q is not None:
            self.Q[:] = Q
            Q_address = self._Qa
        if self._nlc_fn(self._pa, self._xa, ref, gains, Q_address, self._out_a):
            raise ValueError("singular configuration")
        return self.law_out.tolist()

    def nlc_dob_law(self, q, qd, ref: int, gains: int, observer: int) -> list[float]:
        """Eq. (13)-(15) in the kernel (lr_nlc_dob_law): [u1, u2, d_hat1, d_hat2] as floats.

        u is eq. (5) less d_hat, the estimate before this sample advanced it;
        ``observer`` is the address of [h H^-1, P, d_hat] (10 floats), whose
        d_hat the kernel advances.
        """
        self.q[:] = q
        self.qd[:] = qd
        if self._nlc_dob_fn(self._pa, self._xa, ref, gains, observer, self._out_a):
            raise ValueError("singular configuration")
        return self.law_out[:4].tolist()

    def fl_law(self, q, qd, ref: int, kp: float, kd: float) -> list[float]:
        """The rigid computed torque of ``fl`` in the kernel (lr_fl_law): [u1, u2] as floats.

        ``ref`` is the address of [q_d, q_d', q_d''] of the rigid feedforward.
        """
        self.q[:] = q
        self.qd[:] = qd
        if self._fl_fn(self._pa, self._xa, ref, kp, kd, self._out_a):
            raise ValueError("singular configuration")
        return self.law_out[:2].tolist()

    def momentum_correct(self, q, qd, observer: int) -> None:
        """nlc-mdob's observer corrected with the measurement (lr_momentum_correct).

        ``observer`` is the address of MomentumObserver.block, updated in place.
        """
        self.q[:] = q
        self.qd[:] = qd
        if self._correct_fn(self._pa, self._xa, observer):
            raise ValueError("singular configuration")

    def momentum_commit(self, q, qd, observer: int) -> None:
        """The sample (q, qd) and its model acceleration remembered in the observer (lr_momentum_commit)."""
        self.q[:] = q
        self.qd[:] = qd
        if self._commit_fn(self._pa, self._xa, observer):
            raise ValueError("singular configuration")

    def load_reference(self, ref: int, path: int, load: int, d_hat: int) -> int:
        """nlc-mdob's desired state for the filtered load (lr_load_reference): the address of its row.

        ``ref``: [q_d, q_d', q_d''] (3 nq); ``path``: the EE's [pos, vel, acc]
        (6); ``load``: [gain, Kee^-1, d_load], whose d_load the kernel filters
        towards ``d_hat`` (2 + n) in place. The row is :attr:`load_row`.
        """
        err = self._load_reference_fn(self._pa, ref, path, load, d_hat, self._load_row_a)
        if err:
            raise ValueError(f"EE path point out of reach (servo inversion failed, code {err})")
        return self._load_row_a


class _Buffers:
    """The model's calls' arguments and results, in arrays of fixed addresses.

    Taking a numpy array's address costs about 3 µs, more than most of the
    kernel's calls: an input is copied into its buffer here, a result copied
    out of its own, so a call takes a few microseconds and the values are
    those the kernel gets and gives (the copies are exact).
    """

    _SHAPES = {"c": (2,), "C": (2, None), "g": (2,), "r": (2,), "J": (2, None), "jd": (2,), "M": (None, None),
               "f": (None,), "Bu": (None, 2), "lq": (2,), "lu": (2, 2), "qdd": (None,), "lam": (2,)}

    def __init__(self, nq: int):
        self.q, self.qd, self.Q, self._zeros = (np.zeros(nq) for _ in range(4))
        self._out = {name: np.empty(tuple(nq if n is None else n for n in shape))
                     for name, shape in self._SHAPES.items()}
        self._address = {name: native.address(a) for name, a in self._out.items()}
        self._q, self._qd, self._Q, self._zero = (native.address(a) for a in (self.q, self.qd, self.Q, self._zeros))

    def put_q(self, q) -> int:
        self.q[:] = q
        return self._q

    def put_qd(self, qd) -> int:
        """qd's buffer; None: zero velocities."""
        if qd is None:
            return self._zero
        self.qd[:] = qd
        return self._qd

    def put_Q(self, Q) -> int:
        """Q's buffer; None: no applied force."""
        if Q is None:
            return self._zero
        self.Q[:] = Q
        return self._Q

    def at(self, *names: str) -> tuple[int, ...]:
        return tuple(self._address[name] for name in names)

    def get(self, *names: str) -> tuple[np.ndarray, ...]:
        """Copies of the results (a caller may keep them)."""
        return tuple(self._out[name].copy() for name in names)
