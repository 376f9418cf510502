"""The robot model against the checks of docs/model.md §8 and against independent references.

The references: finite differences (Jacobians), a brute-force point-mass
derivation of M and f' (the closed forms), beam theory (static deflection),
a full FE model of the whole mechanism (eigenfrequencies), energy
conservation and the rigid limit (the dynamics as a whole), a tight adaptive
integrator (the plant's fixed-step kernel).
"""
import json
import subprocess
import sys

import numpy as np
import pytest

from flexlambda import cli

from flexlambda.robot.model.beam import StripFE
from flexlambda.robot.model.linearize import (ee_transmission_zeros, locked_cart_eigenfrequencies, static_ee_deflection)
from flexlambda.robot.model.mechanism_fe import MechanismFE
from flexlambda.robot.model.plant import equilibrium_state
from flexlambda.robot.model.robot import DynamicsBuffers, RobotModel
from flexlambda.robot.model.simulate import simulate, simulate_adaptive
from flexlambda.robot.parameters import load_parameter_set

X_START = (-0.59, -0.5)
X_END = (-0.81, -0.3)


@pytest.fixture(scope="module")
def params():
    return load_parameter_set("robot")


@pytest.fixture(scope="module")
def model(params):
    return RobotModel(params)


def drive_forces(t, q=None, qd=None):
    """±50 N on the carts, out of phase: keeps the mechanism in its workspace for 0.9 s."""
    u = [50.0 * np.cos(2 * np.pi * 5 * t), -50.0 * np.cos(2 * np.pi * 5 * t + 0.5)]
    return u, (0.0, 0.0)


def random_states(model, count, seed=0, elastic=5e-3):
    """Assembled (q, qd) around the task's workspace, with bent strip and moving carts."""
    rng = np.random.default_rng(seed)
    states = []
    for _ in range(count):
        x_ee = rng.uniform(-0.85, -0.55)
        y_ee = rng.uniform(-0.55, -0.28)
        q_rigid = model.rigid_inverse_kinematics(x_ee, y_ee)
        x = model.state_from(q_rigid, np.zeros(model.nq))
        x[2:2 + model.n] = rng.uniform(-elastic, elastic, model.n)
        x[2 + model.n:] = rng.uniform(-0.5, 0.5, 2 + model.n)
        states.append(model.expand(x))
    return states


# -- M and the Jacobians ----------------------------------------------------------

def test_mass_matrix_is_symmetric_positive_definite(model):
    for q, qd in random_states(model, 8):
        M, _ = model.mass_force(q, qd)
        assert np.allclose(M, M.T, rtol=0, atol=1e-14)
        assert np.linalg.eigvalsh(M).min() > 1e-4


def _central(fun, q, k, h=1e-6):
    dq = np.zeros_like(q)
    dq[k] = h
    return (fun(q + dq) - fun(q - dq)) / (2 * h)


def test_ee_jacobian_against_finite_differences(model):
    for q, qd in random_states(model, 5, seed=1):
        r, J, Jd_qd = model.ee(q, qd)
        J_fd = np.column_stack([_central(lambda x: model.ee(x)[0], q, k) for k in range(model.nq)])
        assert J == pytest.approx(J_fd, abs=1e-8)
        # (dJ/dt) qd: the EE acceleration along q + qd t (no qdd)
        h = 1e-4
        acc = (model.ee(q + h * qd)[0] - 2 * r + model.ee(q - h * qd)[0]) / h**2
        assert Jd_qd == pytest.approx(acc, abs=1e-6)


def test_constraint_jacobian_against_finite_differences(model):
    for q, qd in random_states(model, 5, seed=2):
        c, C, gamma = model.constraint(q, qd)
        assert np.abs(c).max() < 1e-14  # assembled
        C_fd = np.column_stack([_central(lambda x: model.constraint(x)[0], q, k) for k in range(model.nq)])
        assert C == pytest.approx(C_fd, abs=1e-8)
        assert np.abs(C @ qd).max() < 1e-14  # expanded rates are consistent
        h = 1e-4
        cdd = (model.constraint(q + h * qd)[0] + model.constraint(q - h * qd)[0]) / h**2
        assert gamma == pytest.approx(-cdd, abs=1e-6)  # C qdd = gamma


def test_rigid_mechanism_puts_the_ee_below_cart_2(model):
    for x_ee, y_ee in [X_START, X_END, (-0.7, -0.4)]:
        q = model.rigid_inverse_kinematics(x_ee, y_ee)
        assert model.ee(q)[0] == pytest.approx([x_ee, y_ee], abs=1e-12)
        assert q[1] == pytest.approx(x_ee, abs=1e-12)
        assert q[0] > q[1]  # the assembly branch of docs/model.md §1
    assert model.rigid_inverse_kinematics(*X_START)[0] == pytest.approx(0.0345, abs=1e-4)


# -- M and f' against a brute-force derivation ----------------------------------------

class PointMasses:
    """The robot as a cloud of point masses, positions as plain functions of q.

    The strip by 4-point Gauss quadrature per element (exact for the cubic
    Hermite shapes squared), the short link by Gauss points along it, the
    mid-joint, EE and cart masses as points. M = sum m J^T J and the
    quadratic velocity forces sum m J^T (dJ/dt qd) with J from finite differences.
    """

    def __init__(self, model: RobotModel):
        prm, strip = model.params, model.strip
        fe = StripFE(strip, model.n_elements)
        _, shapes = fe.modes(model.n)
        gx, gw = np.polynomial.legendre.leggauss(4)
        xi, w = [], []
        for e in range(fe.n_elements):
            xi.extend(fe.nodes[e] + fe.le * (gx + 1) / 2)
            w.extend(strip.mass_per_length * fe.le / 2 * gw)
        xi += [strip.xi_mid, strip.length]
        w += [strip.m_mid, strip.m_tip]
        self.xi = np.array(xi)
        self.phi = np.array([fe.deflection(shapes, x) for x in np.minimum(self.xi, strip.length - 1e-15)])
        self.eta = prm["L2"] * (gx + 1) / 2
        self.m = np.concatenate([w, prm["m_short"] / 2 * gw, [prm["m_cart1"], prm["m_cart2"]]])
        self.model = model

    def positions(self, q):
        s1, s2, a1, a2 = q[:4]
        wdef = self.phi @ q[4:]
        ca, sa = np.cos(a1), np.sin(a1)
        link = np.column_stack([s1 + ca * self.xi - sa * wdef, sa * self.xi + ca * wdef])
        short = np.column_stack([s2 + np.cos(a2) * self.eta, np.sin(a2) * self.eta])
        carts = np.array([[s1, 0.0], [s2, 0.0]])
        return np.vstack([link, short, carts])

    def jacobian(self, q, h=1e-6):
        return np.stack([_central(self.positions, q, k, h) for k in range(q.size)], axis=-1)  # (P, 2, nq)

    def mass_force(self, q, qd, h=1e-3):
        """M and f' without the elastic and damping forces (which are modal by construction)."""
        J = self.jacobian(q)
        M = np.einsum("p,pik,pil->kl", self.m, J, J)
        # dJ/dt qd = the points' accelerations along q + qd t; Richardson-extrapolated
        def acc(step):
            return (self.positions(q + step * qd) - 2 * self.positions(q) + self.positions(q - step * qd)) / step**2
        a = (4 * acc(h / 2) - acc(h)) / 3
        k = np.einsum("p,pik,pi->k", self.m, J, a)
        gravity = np.einsum("p,pik,i->k", self.m, J, [0.0, self.model.params["g_y"]])
        return M, gravity - k


@pytest.mark.parametrize("n_modes, g_y", [(1, 0.0), (3, 0.0), (2, 9.81)])
def test_mass_and_forces_match_a_brute_force_derivation(params, n_modes, g_y):
    model = RobotModel(dict(params, g_y=g_y), n_modes=n_modes)
    brute = PointMasses(model)
    assert brute.m.sum() == pytest.approx(model.link.mass + params["m_short"] + params["m_cart1"]
                                          + params["m_cart2"], rel=1e-12)
    for q, qd in random_states(model, 4, seed=3, elastic=2e-2):
        M, fp = model.mass_force(q, qd)
        M_ref, inertial_ref = brute.mass_force(q, qd)
        elastic = np.zeros(model.nq)
        elastic[4:] = model.link.Kee @ q[4:] + model.link.Dee @ qd[4:]
        assert M == pytest.approx(M_ref, rel=1e-7, abs=1e-9 * np.abs(M_ref).max())
        assert fp + elastic == pytest.approx(inertial_ref, rel=1e-7, abs=1e-8 * np.abs(inertial_ref).max())


# -- eq. (3)-(4): the reduced form ------------------------------------------------

def test_reduced_form_matches_the_kkt_accelerations(model):
    rng = np.random.default_rng(4)
    buffers = DynamicsBuffers(model)
    for q, qd in random_states(model, 6, seed=5):
        M, f, Bu, lam_q, lam_u = model.reduced(q, qd, with_multipliers=True)
        Mp, fp = model.mass_force(q, qd)
        _, C, gamma = model.constraint(q, qd)
        for _ in range(3):
            u = rng.uniform(-60, 60, 2)
            Q = np.zeros(model.nq)
            Q[:2] = u
            qdd = buffers.accel(q, qd, Q).copy()
            lam = buffers.lam.copy()
            assert M @ qdd == pytest.approx(f + Bu @ u, rel=1e-10, abs=1e-10)
            assert lam == pytest.approx(lam_q + lam_u @ u, rel=1e-10, abs=1e-10)
            # the KKT system itself: eq. (1) and the acceleration-level constraint
            assert Mp @ qdd == pytest.approx(fp + Q + C.T @ lam, rel=1e-10, abs=1e-10)
            assert C @ qdd == pytest.approx(gamma, abs=1e-10)
        Mb, fb, Bb = buffers.reduced(q, qd)
        assert np.array_equal(Mb, M) and np.array_equal(fb, f) and np.array_equal(Bb, Bu)


# -- simulation checks (docs/model.md §8) ---------------------------------------------

def test_energy_is_conserved_without_damping_friction_and_inputs(params):
    model = RobotModel(dict(params, zeta=0.0))
    x0 = equilibrium_state(model, *X_START)
    m = 2 + model.n
    x0[2:m] = [0.01]  # bent strip
    x0[m:] = [0.05, -0.08, 0.2]  # moving carts and strip
    e0 = model.energy(*model.expand(x0))
    traj = simulate_adaptive(model, x0, 1.0, lambda t, q, qd: ((0.0, 0.0), (0.0, 0.0)),
                             t_eval=np.linspace(0, 1, 201))
    energy = np.array([model.energy(q, qd) for q, qd in zip(traj.q, traj.qd)])
    assert np.abs(traj.q[:, 4]).max() > 5e-3  # the strip did vibrate
    assert np.abs(energy / e0 - 1).max() < 1e-6


def test_energy_decays_with_modal_damping(model):
    x0 = equilibrium_state(model, *X_START)
    x0[2] = 0.01
    traj = simulate(model, x0, 0.5, lambda t, q, qd: ((0.0, 0.0), (0.0, 0.0)))
    energy = np.array([model.energy(q, qd) for q, qd in zip(traj.q, traj.qd)])
    assert np.all(np.diff(energy) <= 1e-12 * energy[0])
    assert energy[-1] < 0.95 * energy[0]


def test_a_very_stiff_strip_puts_the_ee_below_cart_2(model):
    stiff = model.with_stiffness_factor(1e6)
    x0 = equilibrium_state(stiff, *X_START)
    # 3.5 kHz strip: RK4 substeps well below 1/omega
    traj = simulate(stiff, x0, 0.3, drive_forces, step=1e-3, internal_step=1e-5)
    assert np.ptp(traj.q[:, 1]) > 5e-3  # the carts did move
    assert np.abs(traj.r_ee[:, 0] - traj.q[:, 1]).max() < 1e-6
    # the flexible strip under the same drive does not keep the EE below cart 2
    flexible = simulate(model, equilibrium_state(model, *X_START), 0.3, drive_forces)
    assert np.abs(flexible.r_ee[:, 0] - flexible.q[:, 1]).max() > 1e-4


def test_constraint_drift_under_large_drive_forces(model):
    traj = simulate(model, equilibrium_state(model, *X_START), 0.9, drive_forces)
    assert np.ptp(traj.q[:, 0]) > 5e-3 and np.abs(traj.q[:, 4]).max() > 1e-4
    drift = [model.constraint(q, qd) for q, qd in zip(traj.q, traj.qd)]
    assert max(np.abs(c).max() for c, _, _ in drift) < 1e-9
    assert max(np.abs(C @ qd).max() for (_, C, _), qd in zip(drift, traj.qd)) < 1e-9


def test_fixed_step_plant_against_the_adaptive_reference(model):
    x0 = equilibrium_state(model, *X_START)
    fixed = simulate(model, x0, 0.9, drive_forces, step=1e-3, internal_step=2.5e-4)
    reference = simulate_adaptive(model, x0, 0.9, drive_forces, hold=1e-3)
    assert np.array_equal(fixed.t, reference.t)
    assert np.abs(fixed.r_ee - reference.r_ee).max() < 1e-7


# -- eigenfrequencies and static deflection ---------------------------------------

@pytest.fixture(scope="module")
def start_state(model):
    return equilibrium_state(model, *X_START)


@pytest.fixture(scope="module")
def mechanism_fe(params, model, start_state):
    return MechanismFE(params, model.expand(start_state)[0])


def test_mechanism_fe_closes_the_loop(mechanism_fe):
    assert mechanism_fe.closure_gap < 1e-12


def test_first_eigenfrequency_against_the_full_fe_model(params, model, start_state, mechanism_fe):
    f_fe = mechanism_fe.eigenfrequencies(5)
    errors = {}
    for n in (1, 2, 3, 4):
        reduced = RobotModel(params, n_modes=n)
        f = locked_cart_eigenfrequencies(reduced, equilibrium_state(reduced, *X_START))
        assert len(f) == n
        # the locked-cart linearization is the modal problem eig(Kee, Mee)
        assert f == pytest.approx(np.sqrt(np.diag(reduced.link.Kee) / np.diag(reduced.link.Mee)) / (2 * np.pi),
                                  rel=1e-6)
        errors[n] = np.abs(f / f_fe[:n] - 1)
    assert errors[1][0] < 0.03
    # converging: each added mode brings in the FE model's next frequency, the
    # lower ones do not get worse
    for n in (2, 3, 4):
        assert errors[n][-1] < 1e-3
        assert np.all(errors[n][:-1] <= errors[n - 1] + 1e-6)


def test_full_fe_model_converges_in_its_element_count(params, model, start_state):
    q = model.expand(start_state)[0]
    f = [MechanismFE(params, q, n_elements=ne).eigenfrequencies(2) for ne in (4, 8, 16, 32)]
    err = [np.abs(fk / f[-1] - 1).max() for fk in f[:-1]]
    assert err[0] > err[1] > err[2]
    # the short link is rigid: a stiffer one changes nothing that matters
    stiffer = MechanismFE(params, q, rigid_factor=1e6).eigenfrequencies(2)
    assert stiffer == pytest.approx(MechanismFE(params, q).eigenfrequencies(2), rel=1e-5)


def _beam_theory_compliance(strip):
    span, overhang = strip.xi_mid, strip.length - strip.xi_mid
    return overhang**2 * (span + overhang) / (3 * strip.EI)


def test_static_deflection_against_beam_theory(params, model, start_state, mechanism_fe):
    q = model.expand(start_state)[0]
    normal = np.array([-np.sin(q[2]), np.cos(q[2])])  # the strip's lateral direction
    delta = _beam_theory_compliance(model.strip)
    # the strip's FE model and the full FE model of the mechanism
    assert StripFE(model.strip, model.n_elements).static_tip_compliance() == pytest.approx(delta, rel=1e-6)
    for force in ([1.0, 0.0], [0.0, 1.0]):
        lateral = normal @ force
        d_fe = mechanism_fe.static_ee_deflection(force)
        assert normal @ d_fe == pytest.approx(lateral * delta, rel=2e-6)
    # the reduced model: lateral only, converging to beam theory as n grows
    errors = []
    for n in (1, 2, 3, 4, 6):
        reduced = RobotModel(params, n_modes=n)
        d = static_ee_deflection(reduced, equilibrium_state(reduced, *X_START), [1.0, 0.0])
        assert normal[0] * d[1] - normal[1] * d[0] == pytest.approx(0.0, abs=1e-12)
        errors.append(abs(normal @ d / (normal[0] * delta) - 1))
    assert errors[0] < 0.005
    assert all(b < a for a, b in zip(errors, errors[1:]))
    assert errors[-1] < 1e-5


def test_ee_output_is_non_minimum_phase(params):
    model = RobotModel(params, n_modes=1)
    for point in (X_START, X_END):
        zeros = ee_transmission_zeros(model, equilibrium_state(model, *point))
        assert len(zeros) == 2
        assert np.abs(zeros.imag).max() < 1e-6
        assert zeros.real == pytest.approx([-83.3, 90.2], abs=0.2)
        # In the chord frame the mid-joint force does no work on qe, and with
        # the EE held s1 stays and alpha1 follows -w_tip/L1: the zero dynamics
        # are (Mee - S2 phi_tip / L1) qe'' + Dee qe' + Kee qe = 0 whatever the
        # pose, the carts or the short link.
        link = model.link
        m_zero = link.Mee[0, 0] - link.S2[0] * link.phi_tip[0] / params["L1"]
        assert m_zero < 0  # the saddle
        expected = np.sort(np.roots([m_zero, link.Dee[0, 0], link.Kee[0, 0]]).real)
        assert zeros.real == pytest.approx(expected, rel=1e-6)


# -- the `flexlambda model` command ---------------------------------------------------

def test_model_command_json(capsys, params, model, start_state, mechanism_fe):
    assert cli.main(["model", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    for key in ("eigenfrequencies_hz", "fe_eigenfrequencies_hz", "static_deflection_m", "q_start",
                "ee_transmission_zeros", "ee_transmission_zeros_x_end", "masses_kg", "n_modes"):
        assert key in data
    assert data["n_modes"] == params["n_modes"]
    assert data["q_start"] == pytest.approx(model.expand(start_state)[0].tolist(), abs=1e-12)
    assert data["eigenfrequencies_hz"] == sorted(data["eigenfrequencies_hz"])
    assert len(data["eigenfrequencies_hz"]) == model.n
    assert data["eigenfrequencies_hz"][0] == pytest.approx(data["fe_eigenfrequencies_hz"][0], rel=0.03)
    assert data["fe_eigenfrequencies_hz"] == pytest.approx(mechanism_fe.eigenfrequencies(4).tolist())
    m = data["masses_kg"]
    assert m["total"] == pytest.approx(m["cart1"] + m["cart2"] + m["long_link"] + m["short_link"])
    assert m["long_link"] == pytest.approx(m["strip"] + m["mid_joint"] + m["ee"])
    # 1 N: lateral to the strip, about the beam-theory compliance times the lateral part
    q = np.array(data["q_start"])
    normal = np.array([-np.sin(q[2]), np.cos(q[2])])
    for axis, force in (("x", [1, 0]), ("y", [0, 1])):
        vector = np.array(data["static_deflection_vectors_m"][axis])
        assert data["static_deflection_m"][axis] == pytest.approx(np.linalg.norm(vector))
        assert normal @ vector == pytest.approx(normal @ force * data["beam_theory_compliance_m_per_n"], rel=5e-3)
    for key in ("ee_transmission_zeros", "ee_transmission_zeros_x_end"):
        zeros = np.array(data[key])
        assert zeros.shape == (2, 2)
        assert zeros[:, 0].min() < 0 < zeros[:, 0].max()
    assert data["minimum_phase"] is False


def test_model_command_table_and_modes(capsys):
    assert cli.main(["model", "--modes", "3"]) == 0
    out = capsys.readouterr().out
    assert "carts locked, full FE [Hz]" in out and "minimum phase" in out
    assert cli.main(["model", "--modes", "0"]) == 2
    assert "--modes" in capsys.readouterr().err


def test_model_command_as_a_process():
    done = subprocess.run([sys.executable, "-m", "flexlambda.cli", "model", "--json", "--modes", "2"],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    data = json.loads(done.stdout)
    assert len(data["eigenfrequencies_hz"]) == 2
    assert data["eigenfrequencies_hz"][1] == pytest.approx(data["fe_eigenfrequencies_hz"][1], rel=1e-3)
