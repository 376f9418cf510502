"""The long link: a planar Euler-Bernoulli finite element model of the strip
and its modal reduction in the chord frame.

The chord frame has its origin at the cart-1 joint and its x-axis through the
mid joint, so the lateral deflection w(xi) vanishes at xi = 0 and at the mid
joint: the mode shapes are those of the strip pinned at both points with the
overhang carrying the end-effector mass. They are tip-normalized, phi_i(L1) = 1,
so the elastic coordinate qe_i is the tip deflection of mode i in metres.

The floating-frame formulation needs a handful of shape integrals over the
link's mass (strip plus point masses); :class:`ModalLink` carries them.
"""
from __future__ import annotations

import functools
import hashlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..cache import cached_arrays, user_cache_file

CODE = Path(__file__).read_bytes()  # part of the modes' (and the feedforward's) cache key: changed code, new modes

# Hermite cubic shape functions on a beam element, local coordinate z in [0, 1].


def _hermite(z: float, length: float) -> np.ndarray:
    return np.array([1 - 3 * z**2 + 2 * z**3, length * (z - 2 * z**2 + z**3),
                     3 * z**2 - 2 * z**3, length * (-z**2 + z**3)])


def _hermite_dd(z: float, length: float) -> np.ndarray:
    """Second derivative with respect to xi (curvature per unit nodal value)."""
    return np.array([-6 + 12 * z, length * (-4 + 6 * z), 6 - 12 * z, length * (-2 + 6 * z)]) / length**2


@dataclass(frozen=True)
class Strip:
    """Geometry and material of the long link (SI units)."""

    length: float  # L1, cart-1 joint to end-effector
    xi_mid: float  # position of the mid joint on the link
    E: float
    rho: float
    width: float  # out of plane
    thickness: float  # in plane: bending is about the thin direction
    m_mid: float  # point mass of the mid joint hardware
    m_tip: float  # end-effector mass

    @property
    def area(self) -> float:
        return self.width * self.thickness

    @property
    def EI(self) -> float:
        return self.E * self.width * self.thickness**3 / 12.0

    @property
    def mass_per_length(self) -> float:
        return self.rho * self.area

    @classmethod
    def from_parameters(cls, p: dict) -> "Strip":
        return cls(length=p["L1"], xi_mid=p["xi_mid"], E=p["E"], rho=p["rho"], width=p["b"],
                   thickness=p["h"], m_mid=p["m_mid"], m_tip=p["m_ee"])


class StripFE:
    """Lateral-bending finite element model of the strip in the chord frame.

    DOFs per node: lateral deflection w and rotation w'. Nodes are equally
    spaced; the element count is rounded up so that the mid joint is a node.
    """

    def __init__(self, strip: Strip, n_elements: int):
        if n_elements < 2:
            raise ValueError("the strip needs at least two elements")
        ratio = strip.xi_mid / strip.length
        # Put the mid joint on a node: smallest count >= n_elements that does it.
        n = n_elements
        while abs(round(n * ratio) - n * ratio) > 1e-9 and n < 100 * n_elements:
            n += 1
        self.strip = strip
        self.n_elements = n
        self.nodes = np.linspace(0.0, strip.length, n + 1)
        self.le = strip.length / n
        self.mid_node = int(round(n * ratio))
        self.K, self.M = self._assemble()

    def _assemble(self) -> tuple[np.ndarray, np.ndarray]:
        s, l = self.strip, self.le
        ke = s.EI / l**3 * np.array([[12, 6 * l, -12, 6 * l], [6 * l, 4 * l**2, -6 * l, 2 * l**2],
                                     [-12, -6 * l, 12, -6 * l], [6 * l, 2 * l**2, -6 * l, 4 * l**2]])
        me = s.mass_per_length * l / 420 * np.array(
            [[156, 22 * l, 54, -13 * l], [22 * l, 4 * l**2, 13 * l, -3 * l**2],
             [54, 13 * l, 156, -22 * l], [-13 * l, -3 * l**2, -22 * l, 4 * l**2]])
        ndof = 2 * (self.n_elements + 1)
        K = np.zeros((ndof, ndof))
        M = np.zeros((ndof, ndof))
        for e in range(self.n_elements):
            idx = slice(2 * e, 2 * e + 4)
            K[idx, idx] += ke
            M[idx, idx] += me
        M[2 * self.mid_node, 2 * self.mid_node] += s.m_mid
        M[-2, -2] += s.m_tip
        return K, M

    @property
    def free_dofs(self) -> np.ndarray:
        """All DOFs but the lateral deflections at the two pins."""
        pinned = {0, 2 * self.mid_node}
        return np.array([i for i in range(self.K.shape[0]) if i not in pinned])

    def modes(self, n_modes: int) -> tuple[np.ndarray, np.ndarray]:
        """The first ``n_modes`` eigenpairs: (omega [rad/s], shapes [ndof, n]), tip-normalized.

        Kept in the user's cache (robot/cache.py) by the eigenproblem's matrices and this
        module's code: a process that builds an unchanged strip reads its modes from there,
        without the decomposition and without importing scipy.linalg.
        """
        key = hashlib.sha256(b"\0".join([CODE, np.__version__.encode(), str(n_modes).encode(),
                                          self.K.tobytes(), self.M.tobytes()])).hexdigest()[:20]
        arrays = cached_arrays(user_cache_file(f"modes-{key}.npz"),
                               lambda: dict(zip(("omega", "shapes"), self._decompose(n_modes))))
        return arrays["omega"], arrays["shapes"]

    def _decompose(self, n_modes: int) -> tuple[np.ndarray, np.ndarray]:
        free = self.free_dofs
        # Rotations scaled by the element length: the same eigenproblem, far
        # better conditioned (deflections and l*w' have the same magnitude).
        scale = np.where(np.arange(self.K.shape[0]) % 2, 1.0 / self.le, 1.0)[free]
        K = self.K[np.ix_(free, free)] * np.outer(scale, scale)
        M = self.M[np.ix_(free, free)] * np.outer(scale, scale)
        # The flexibility form M v = mu K v, mu = 1/omega^2: the lowest modes are
        # its largest, best-separated eigenvalues, so round-off does not grow
        # with the element count as it does for K v = omega^2 M v.
        from scipy.linalg import eigh  # here, where the decomposition runs: a cache hit never imports it

        size = K.shape[0]
        mu, vec = eigh(M, K, subset_by_index=[size - n_modes, size - 1], driver="gvx")
        mu, vec = mu[::-1], vec[:, ::-1]
        w2 = 1.0 / mu
        shapes = np.zeros((self.K.shape[0], n_modes))
        shapes[free] = vec * scale[:, None]
        shapes /= shapes[-2]  # phi_i(L1) = 1
        return np.sqrt(w2), shapes

    def static_tip_compliance(self) -> float:
        """Tip deflection per unit lateral tip force of the full FE model [m/N]."""
        free = self.free_dofs
        f = np.zeros(self.K.shape[0])
        f[-2] = 1.0
        w = np.linalg.solve(self.K[np.ix_(free, free)], f[free])
        return float(w[-2])

    def element_at(self, xi: float) -> tuple[int, float]:
        """Element index and local coordinate of the material point ``xi``."""
        e = min(int(xi / self.le), self.n_elements - 1)
        return e, xi / self.le - e

    def curvature(self, shapes: np.ndarray, xi: float) -> np.ndarray:
        """w''(xi) of each shape; at a node, the mean of the two elements' values."""
        e, z = self.element_at(xi)
        values = [_hermite_dd(z, self.le) @ shapes[2 * e:2 * e + 4]]
        if abs(z) < 1e-9 and e > 0:
            values.append(_hermite_dd(1.0, self.le) @ shapes[2 * e - 2:2 * e + 2])
        return np.mean(values, axis=0)

    def deflection(self, shapes: np.ndarray, xi: float) -> np.ndarray:
        e, z = self.element_at(xi)
        return _hermite(z, self.le) @ shapes[2 * e:2 * e + 4]

    def integrals(self, shapes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Exact integrals of each shape over the link's mass: int phi dm, int xi*phi dm."""
        l, mu = self.le, self.strip.mass_per_length
        int_n = l * np.array([0.5, l / 12, 0.5, -l / 12])
        int_zn = l * np.array([3 / 20, l / 30, 7 / 20, -l / 20])  # int z*N dz, times l
        s1 = np.zeros(shapes.shape[1])
        s2 = np.zeros(shapes.shape[1])
        for e in range(self.n_elements):
            block = shapes[2 * e:2 * e + 4]
            x0 = self.nodes[e]
            s1 += mu * int_n @ block
            s2 += mu * (x0 * int_n + l * int_zn) @ block
        tip = shapes[-2]
        s1 += self.strip.m_tip * tip
        s2 += self.strip.m_tip * self.strip.length * tip
        return s1, s2


@dataclass(frozen=True)
class ModalLink:
    """The reduced long link: what the floating-frame equations need."""

    n_modes: int
    mass: float  # strip + point masses
    c0: float  # int xi dm
    I0: float  # int xi^2 dm
    S1: np.ndarray  # int phi_i dm
    S2: np.ndarray  # int xi phi_i dm
    Mee: np.ndarray  # int phi_i phi_j dm
    Kee: np.ndarray  # modal stiffness
    Dee: np.ndarray  # modal damping
    phi_tip: np.ndarray  # phi_i(L1) (= 1, tip-normalized)
    strain_gauge: np.ndarray  # surface strain at the gauge per unit qe_i: (h/2) phi_i''(xi_g)
    omega: np.ndarray  # pinned-pinned-overhang eigenfrequencies [rad/s]


@functools.lru_cache(maxsize=32)
def reduce_link(strip: Strip, n_elements: int, n_modes: int, zeta: float, xi_gauge: float) -> ModalLink:
    """Modal reduction of the strip to ``n_modes`` tip-normalized modes.

    Cached: a plant and a model-based controller built from the same
    parameters share one reduction.
    """
    fe = StripFE(strip, n_elements)
    omega, shapes = fe.modes(n_modes)
    Mee = shapes.T @ fe.M @ shapes
    Kee = shapes.T @ fe.K @ shapes
    # Eigenvectors are M- and K-orthogonal; drop round-off off the diagonal.
    Mee = np.diag(np.diag(Mee))
    Kee = np.diag(np.diag(Kee))
    Dee = np.diag(2 * zeta * omega * np.diag(Mee))
    S1, S2 = fe.integrals(shapes)
    mu, L, s = strip.mass_per_length, strip.length, strip
    mass = mu * L + s.m_mid + s.m_tip
    c0 = mu * L**2 / 2 + s.m_mid * s.xi_mid + s.m_tip * L
    I0 = mu * L**3 / 3 + s.m_mid * s.xi_mid**2 + s.m_tip * L**2
    gauge = 0.5 * strip.thickness * fe.curvature(shapes, xi_gauge)
    return ModalLink(n_modes=n_modes, mass=mass, c0=c0, I0=I0, S1=S1, S2=S2, Mee=Mee, Kee=Kee, Dee=Dee,
                     phi_tip=shapes[-2].copy(), strain_gauge=np.atleast_1d(gauge), omega=omega)
