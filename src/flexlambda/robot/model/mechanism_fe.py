"""A full planar finite element model of the whole mechanism, carts locked.

This is the independent reference for the reduced model's eigenfrequencies
and static compliance: nothing of the floating-frame formulation, the chord
frame or the modal reduction enters it. Both links are 2D frame elements
(axial + Euler-Bernoulli bending, DOFs u_x, u_y, theta per node in world
coordinates) laid out along the links at the given pose:

- the long link from the cart-1 pin to the end-effector, the mid joint on a
  node;
- the short link from the cart-2 pin to the mid joint, made rigid by a large
  stiffness (``rigid_factor`` times the strip's EA and EI) and carrying its
  mass as a consistent distribution;
- pins at the carts (translations fixed, rotations free), a hinge at the mid
  joint (translations shared, rotations separate), the mid-joint and EE point
  masses on the long link's nodes.
"""
from __future__ import annotations

import numpy as np
from scipy.linalg import eigh

from .beam import Strip


def _frame_element(EA: float, EI: float, mu: float, length: float, angle: float
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Stiffness and consistent mass of a planar frame element in world coordinates.

    Local DOF order (u1, v1, theta1, u2, v2, theta2): u axial, v lateral.
    """
    l = length
    k = np.zeros((6, 6))
    m = np.zeros((6, 6))
    ax, bend = [0, 3], [1, 2, 4, 5]
    k[np.ix_(ax, ax)] = EA / l * np.array([[1, -1], [-1, 1]])
    k[np.ix_(bend, bend)] = EI / l**3 * np.array(
        [[12, 6 * l, -12, 6 * l], [6 * l, 4 * l**2, -6 * l, 2 * l**2],
         [-12, -6 * l, 12, -6 * l], [6 * l, 2 * l**2, -6 * l, 4 * l**2]])
    m[np.ix_(ax, ax)] = mu * l / 6 * np.array([[2, 1], [1, 2]])
    m[np.ix_(bend, bend)] = mu * l / 420 * np.array(
        [[156, 22 * l, 54, -13 * l], [22 * l, 4 * l**2, 13 * l, -3 * l**2],
         [54, 13 * l, 156, -22 * l], [-13 * l, -3 * l**2, -22 * l, 4 * l**2]])
    c, s = np.cos(angle), np.sin(angle)
    R = np.array([[c, s, 0], [-s, c, 0], [0, 0, 1]])  # world -> local for one node
    T = np.zeros((6, 6))
    T[:3, :3] = T[3:, 3:] = R
    return T.T @ k @ T, T.T @ m @ T


class MechanismFE:
    """The mechanism at the pose (s1, s2, alpha1, alpha2) with both carts locked.

    Parameters
    ----------
    params : the robot's parameter set (as for RobotModel)
    pose : q or its first four entries [s1, s2, alpha1, alpha2]; the elastic
        coordinates, if given, are ignored (the links are laid out straight)
    n_elements : elements of the long link (rounded up so the mid joint is a
        node); 40 converge the lowest modes to 1e-8 while the problem's
        condition (~ n_elements^4) stays harmless
    n_short : elements of the short link
    rigid_factor : stiffness of the short link relative to the strip's EA, EI
    """

    def __init__(self, params: dict, pose, n_elements: int = 40, n_short: int = 8,
                 rigid_factor: float = 1e4):
        strip = Strip.from_parameters(params)
        s1, s2, alpha1, alpha2 = (float(v) for v in np.asarray(pose, float)[:4])
        n_long = int(n_elements)
        ratio = strip.xi_mid / strip.length
        while abs(round(n_long * ratio) - n_long * ratio) > 1e-9:
            n_long += 1
        self.strip = strip
        self.n_long, self.n_short = n_long, n_short
        self.mid_node = int(round(n_long * ratio))
        e1 = np.array([np.cos(alpha1), np.sin(alpha1)])
        e2 = np.array([np.cos(alpha2), np.sin(alpha2)])
        long_xy = np.array([s1, 0.0]) + np.outer(np.linspace(0.0, strip.length, n_long + 1), e1)
        short_xy = np.array([s2, 0.0]) + np.outer(np.linspace(0.0, params["L2"], n_short + 1), e2)
        self.long_nodes, self.short_nodes = long_xy, short_xy
        # Where the two links meet: the closure of the rigid mechanism at this pose.
        self.closure_gap = float(np.linalg.norm(long_xy[self.mid_node] - short_xy[-1]))

        # DOF numbering: long-link nodes 3 each, then the short link's nodes;
        # its last node shares the translations of the long link's mid node.
        long_dofs = np.arange(3 * (n_long + 1)).reshape(-1, 3)
        base = long_dofs.size
        short_dofs = np.zeros((n_short + 1, 3), int)
        short_dofs[:n_short] = base + np.arange(3 * n_short).reshape(-1, 3)
        short_dofs[n_short, :2] = long_dofs[self.mid_node, :2]
        short_dofs[n_short, 2] = base + 3 * n_short
        ndof = base + 3 * n_short + 1
        self.long_dofs, self.short_dofs = long_dofs, short_dofs

        K = np.zeros((ndof, ndof))
        M = np.zeros((ndof, ndof))
        EA, EI, mu = strip.E * strip.area, strip.EI, strip.mass_per_length
        for e in range(n_long):
            ke, me = _frame_element(EA, EI, mu, strip.length / n_long, alpha1)
            idx = np.concatenate([long_dofs[e], long_dofs[e + 1]])
            K[np.ix_(idx, idx)] += ke
            M[np.ix_(idx, idx)] += me
        for e in range(n_short):
            ke, me = _frame_element(rigid_factor * EA, rigid_factor * EI, params["m_short"] / params["L2"],
                                    params["L2"] / n_short, alpha2)
            idx = np.concatenate([short_dofs[e], short_dofs[e + 1]])
            K[np.ix_(idx, idx)] += ke
            M[np.ix_(idx, idx)] += me
        for dof in long_dofs[self.mid_node, :2]:
            M[dof, dof] += strip.m_mid
        for dof in long_dofs[-1, :2]:
            M[dof, dof] += strip.m_tip
        self.K, self.M = K, M
        pinned = set(long_dofs[0, :2]) | set(short_dofs[0, :2])
        self.free = np.array([i for i in range(ndof) if i not in pinned])
        self.tip_dofs = long_dofs[-1, :2]
        self.link_direction = e1

    def eigenfrequencies(self, count: int = 4) -> np.ndarray:
        """The lowest ``count`` natural frequencies [Hz]."""
        f = self.free
        # All eigenvalues: LAPACK's subset drivers lose ~1e-6 relative on the
        # lowest ones of this ill-conditioned (cond ~ n_elements^4) problem.
        w2 = eigh(self.K[np.ix_(f, f)], self.M[np.ix_(f, f)], eigvals_only=True)
        return np.sqrt(w2[:count]) / (2 * np.pi)

    def static_ee_deflection(self, force) -> np.ndarray:
        """EE displacement [m] (world x, y) under a static EE force [N]."""
        f = self.free
        load = np.zeros(self.K.shape[0])
        load[self.tip_dofs] = force
        u = np.zeros(self.K.shape[0])
        u[f] = np.linalg.solve(self.K[np.ix_(f, f)], load[f])
        return u[self.tip_dofs]
