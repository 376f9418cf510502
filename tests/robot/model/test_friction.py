"""LuGre friction: Stribeck curve, presliding stiffness, stick/break-away, exactness of the z update."""
import math
from pathlib import Path

import numpy as np
import fmpy
import pytest
from lxml import etree
from scipy.integrate import solve_ivp

from flexlambda.cosim.errors import UserError
from flexlambda.robot.model.friction import (LuGre, LuGreParameters, lugre_advance, lugre_force, lugre_step,
                                       stribeck)
from flexlambda.cosim.ssp.reader import read_parameter_set

SSP = Path(__file__).resolve().parents[3] / "ssp"
CART_MASS = 3.0  # kg, m_cart1 of ssp/robot.ssv


@pytest.fixture(scope="module")
def p() -> LuGreParameters:
    return LuGreParameters.from_mapping(read_parameter_set(SSP / "friction.ssv"))


def test_defaults_load_from_the_parameter_file(p):
    assert (p.sigma0, p.sigma1, p.sigma2, p.Fc, p.Fs, p.vs, p.enabled) == (1e5, 300, 15, 8, 12, 0.01, True)


def test_from_mapping_names_what_is_missing_and_refuses_bad_values():
    with pytest.raises(UserError, match="sigma1"):
        LuGreParameters.from_mapping({"sigma0": 1e5, "sigma2": 1, "Fc": 1, "Fs": 2, "vs": 1, "enabled": True})
    good = dict(sigma0=1e5, sigma1=300, sigma2=15, Fc=8, Fs=12, vs=0.01, enabled="true")
    assert LuGreParameters.from_mapping(good).enabled is True
    with pytest.raises(UserError, match="Fc <= Fs"):
        LuGreParameters.from_mapping({**good, "Fs": 4})
    with pytest.raises(UserError, match="Boolean"):
        LuGreParameters.from_mapping({**good, "enabled": "maybe"})


def _steady_force(v, p, h=1e3, steps=3):
    """The force after holding v long enough for the bristles to settle (exact steps)."""
    z = 0.0
    for _ in range(steps):
        z = lugre_advance(z, v, h, p)
    return lugre_force(z, v, p)


@pytest.mark.parametrize("v", [-0.5, -0.05, -0.01, -0.003, -1e-4, 1e-4, 0.003, 0.01, 0.02, 0.1, 1.0])
def test_steady_state_force_is_the_stribeck_curve(p, v):
    expected = stribeck(v, p) * math.copysign(1.0, v) + p.sigma2 * v
    assert _steady_force(v, p) == pytest.approx(expected, rel=1e-12)


def test_stribeck_curve_falls_from_stiction_to_coulomb(p):
    assert stribeck(0.0, p) == p.Fs
    assert stribeck(10 * p.vs, p) == pytest.approx(p.Fc, rel=1e-12)


@pytest.mark.parametrize("amplitude, tolerance", [(1e-6, 2e-2), (1e-7, 2e-3), (1e-8, 2e-4)])
def test_small_harmonic_displacement_shows_the_presliding_stiffness(p, amplitude, tolerance):
    # x = A sin(ωt) at 1 rad/s; the damping terms are in quadrature with x and
    # drop out of the least-squares slope F/x, leaving σ0 as A → 0.
    omega, h = 1.0, 1e-3
    t = np.arange(0.0, 2 * math.pi / omega, h)
    z, forces, xs = 0.0, [], []
    for tk in t:
        v = amplitude * omega * math.cos(omega * (tk + 0.5 * h))  # midpoint velocity held over the step
        z = lugre_advance(z, v, h, p)
        xs.append(amplitude * math.sin(omega * (tk + h)))
        forces.append(lugre_force(z, amplitude * omega * math.cos(omega * (tk + h)), p))
    xs, forces = np.array(xs), np.array(forces)
    slope = float(xs @ forces / (xs @ xs))
    assert slope == pytest.approx(p.sigma0, rel=tolerance)


def _push(p, force, ramp=0.3, duration=0.8, h=1e-4):
    """A free 3 kg cart pushed against LuGre friction by a force ramped up over ``ramp`` and then
    held constant (symplectic Euler). Returns x and v at the end, x 0.2 s earlier, the final z."""
    friction = LuGre(p, n_drives=1)
    x = v = 0.0
    n = int(round(duration / h))
    for k in range(n):
        if k == n - int(round(0.2 / h)):
            x_before = x
        (f_friction,), _ = friction.step([v], h)
        v += h * (force * min(1.0, k * h / ramp) + f_friction) / CART_MASS
        x += h * v
    return x, v, x_before, friction.z[0]


@pytest.mark.parametrize("push", [2.0, 6.0, 10.0])
def test_a_push_below_the_stiction_force_leaves_the_cart_stuck(p, push):
    x, v, x_before, z = _push(p, push)
    # The bristles carry the push (static equilibrium) ...
    assert p.sigma0 * z == pytest.approx(push, rel=1e-6)
    # ... and the cart has moved micrometres (elastic plus a little plastic presliding) and stays there.
    assert 0.0 < x < 300e-6
    assert abs(x - x_before) < 1e-8
    assert abs(v) < 1e-8


def test_a_push_above_the_stiction_force_breaks_the_cart_away(p):
    x, v, x_before, _ = _push(p, 12.5)
    assert x - x_before > 0.02  # slides centimetres in the last 0.2 s
    # ... heading for the sliding equilibrium Fc + σ2 v = push.
    assert 0.1 < v < (12.5 - p.Fc) / p.sigma2 * 1.01


def _reference(z0, v, h, p):
    """Fine integration of ż and of ∫F dt with v held."""
    def rhs(_, y):
        zdot = v - p.sigma0 * abs(v) / stribeck(v, p) * y[0]
        return [zdot, p.sigma0 * y[0] + p.sigma1 * zdot + p.sigma2 * v]
    sol = solve_ivp(rhs, (0.0, h), [z0, 0.0], method="Radau", rtol=1e-12, atol=1e-18)
    return sol.y[0, -1], sol.y[1, -1] / h


@pytest.mark.parametrize("v", [1e-7, -2e-4, 5e-3, -0.05, 0.3])
@pytest.mark.parametrize("h", [1e-4, 1e-3, 1e-2])
def test_z_update_and_step_average_are_exact(p, v, h):
    z0 = -6e-5
    z_exact, mean_exact = _reference(z0, v, h, p)
    mean, z1 = lugre_step(z0, v, h, p)
    assert z1 == pytest.approx(z_exact, rel=1e-9, abs=1e-16)
    assert mean == pytest.approx(mean_exact, rel=1e-8, abs=1e-9)


def test_one_long_step_equals_many_short_ones(p):
    # The exact solution composes: stability and accuracy do not depend on h.
    z_long = lugre_advance(3e-5, -0.02, 0.01, p)
    z = 3e-5
    for _ in range(1000):
        z = lugre_advance(z, -0.02, 1e-5, p)
    assert z_long == pytest.approx(z, rel=1e-12)


def test_zero_velocity_freezes_the_bristles(p):
    assert lugre_step(4e-5, 0.0, 1e-3, p) == (p.sigma0 * 4e-5, 4e-5)


def test_disabled_friction_gives_zero_force():
    off = LuGreParameters(1e5, 300, 15, 8, 12, 0.01, enabled=False)
    assert lugre_force(1e-5, 0.1, off) == 0.0
    assert LuGre(off).step([0.1, -0.1], 1e-3)[0] == [0.0, 0.0]


def test_one_drive_disabled_still_steps_the_other(p):
    off = LuGreParameters(1e5, 300, 15, 8, 12, 0.01, enabled=False)
    mixed, alone = LuGre((off, p)), LuGre(p, n_drives=1)
    for _ in range(5):
        forces, z = mixed.step([0.1, 0.05], 1e-3)
        expected, z_alone = alone.step([0.05], 1e-3)
    assert forces[0] == 0.0 and z[0] == 0.0
    assert forces[1] == expected[0] != 0.0 and z[1] == z_alone[0]


def test_both_drives_at_once_oppose_the_motion_and_keep_their_state(p):
    friction = LuGre(p)
    assert friction.force_on_cart([0.02, -0.02]) == pytest.approx([-(p.sigma1 + p.sigma2) * 0.02,
                                                                   (p.sigma1 + p.sigma2) * 0.02])
    for _ in range(200):
        forces, z = friction.step(np.array([0.2, -0.2]), 1e-3)
    steady = stribeck(0.2, p) + p.sigma2 * 0.2
    assert forces == pytest.approx([-steady, steady], rel=1e-12)
    saved = friction.get_state()
    after = friction.step([0.0, 0.1], 1e-3)
    friction.set_state(saved)
    assert friction.step([0.0, 0.1], 1e-3) == after


def test_parameter_file_is_valid_ssp():
    schema = etree.XMLSchema(etree.parse(str(Path(fmpy.__file__).parent / "ssp" / "schema"
                                             / "SystemStructureParameterValues.xsd")))
    document = etree.parse(str(SSP / "friction.ssv"))
    assert schema.validate(document), schema.error_log


# -- the kernel's update against a plain statement of it ---------------------------------------------

def _stated_stribeck(v, p):
    r = v / p.vs
    return p.Fc + (p.Fs - p.Fc) * math.exp(-r * r)


def _stated_step(z, v, h, p):
    """lugre.c's update written out in Python floats, operation for operation."""
    if not p.enabled:
        return 0.0, z
    if v == 0.0:
        return p.sigma0 * z, z
    g = _stated_stribeck(v, p)
    ah = p.sigma0 * abs(v) / g * h
    z_ss = math.copysign(g / p.sigma0, v)
    phi = -math.expm1(-ah)
    dz = (z_ss - z) * phi
    z_mean = z_ss + (z - z_ss) * (phi / ah)
    return p.sigma0 * z_mean + p.sigma1 * dz / h + p.sigma2 * v, z + dz


def _stated_force(z, v, p):
    if not p.enabled:
        return 0.0
    zdot = v - p.sigma0 * abs(v) / _stated_stribeck(v, p) * z
    return p.sigma0 * z + p.sigma1 * zdot + p.sigma2 * v


def test_the_kernels_update_is_its_statement_to_the_bit(p):
    rng = np.random.default_rng(7)
    off = LuGreParameters(**{**p.__dict__, "enabled": False})
    for params in (p, off):
        for _ in range(300):
            z = float(rng.normal(0.0, 1e-4))
            v = float(rng.choice([0.0, rng.normal(0.0, 1e-3), rng.normal(0.0, 0.1)]))
            h = float(rng.choice([1e-4, 1e-3, 3e-2]))
            assert lugre_step(z, v, h, params) == _stated_step(z, v, h, params)
            assert lugre_force(z, v, params) == _stated_force(z, v, params)
            assert stribeck(v, params) == _stated_stribeck(v, params)


def test_two_drives_step_as_each_drive_alone(p):
    other = LuGreParameters(**{**p.__dict__, "Fc": 4.0, "Fs": 6.0})
    friction = LuGre((p, other), z0=[1e-5, -2e-5])
    z = [1e-5, -2e-5]
    for v in ([0.01, -0.02], [0.0, 0.3], [-1e-4, 1e-6]):
        forces, states = friction.step(v, 1e-3)
        expected = [_stated_step(z[i], v[i], 1e-3, (p, other)[i]) for i in (0, 1)]
        assert forces == [-expected[0][0], -expected[1][0]] and states == [expected[0][1], expected[1][1]]
        z = states
    assert friction.z == z and friction.get_state() == tuple(z)
    assert friction.force_on_cart([0.02, 0.0]) == [-_stated_force(z[0], 0.02, p), -_stated_force(z[1], 0.0, other)]
    friction.set_state([0.0, 0.0])
    assert friction.z == [0.0, 0.0]
    with pytest.raises(ValueError, match="2 drives"):
        friction.set_state([0.0])
