"""Linearization of the plant at a pose, its locked-cart eigenfrequencies and
the transmission zeros of the end-effector output.

The plant's state is the independent set x = [s1, s2, qe, s1', s2', qe']
(model/plant.py), its inputs the cart forces u (and, as a disturbance, the
EE force f); the output is the EE position. A, B, C come from central differences of the compiled right-hand
side, so the linearization checks nothing but the model itself.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from .robot import RobotModel


@dataclass(frozen=True)
class LinearPlant:
    """dx = A x + B u + E f, y = C x + D u about an operating point (deviations; f the EE force)."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    x0: np.ndarray
    u0: np.ndarray
    E: np.ndarray | None = None


def linearize(model: RobotModel, x0, u0=(0.0, 0.0), eps: float = 1e-6) -> LinearPlant:
    """The plant linearized about (x0, u0) by central differences."""
    x0 = np.asarray(x0, float)
    u0 = np.asarray(u0, float)
    nx = x0.size

    def output(x):
        q, _ = model.expand(x)
        return model.ee(q)[0]

    A = np.empty((nx, nx))
    C = np.empty((2, nx))
    for i in range(nx):
        dx = np.zeros(nx)
        dx[i] = eps
        A[:, i] = (model.state_derivative(x0 + dx, u0) - model.state_derivative(x0 - dx, u0)) / (2 * eps)
        C[:, i] = (output(x0 + dx) - output(x0 - dx)) / (2 * eps)
    B, E = np.empty((nx, 2)), np.empty((nx, 2))
    for k in range(2):
        du = np.zeros(2)
        du[k] = eps
        B[:, k] = (model.state_derivative(x0, u0 + du) - model.state_derivative(x0, u0 - du)) / (2 * eps)
        E[:, k] = (model.state_derivative(x0, u0, du) - model.state_derivative(x0, u0, -du)) / (2 * eps)
    return LinearPlant(A, B, C, np.zeros((2, 2)), x0, u0, E)


def hold_sampled(A: np.ndarray, G: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """exp(A h) and int_0^h exp(A s) ds G: the linearization sampled over h for inputs held over the
    sample (zero-order hold), as the controller's commands and the load's mean force act."""
    from scipy.linalg import expm  # here: only designs and the bound sample a linearization

    nx, ni = A.shape[0], G.shape[1]
    block = np.zeros((nx + ni, nx + ni))
    block[:nx, :nx], block[:nx, nx:] = A, G
    E = expm(block * h)
    return E[:nx, :nx], E[:nx, nx:]


def elastic_indices(model: RobotModel) -> np.ndarray:
    """Positions of qe and qe' in the independent state."""
    m = 2 + model.n
    return np.concatenate([np.arange(2, m), np.arange(m + 2, 2 * m)])


def locked_cart_rhs(model: RobotModel, x_carts, f_ee=(0.0, 0.0)) -> Callable[[np.ndarray], np.ndarray]:
    """Right-hand side of the elastic state z = [qe, qe'] with both carts locked
    where ``x_carts`` puts them (its elastic part is ignored), under an EE force.

    Locking is done by the cart forces that keep s'' = 0: the plant's
    accelerations are affine in the cart forces, so they follow from one
    2 x 2 solve. (Dropping the cart rows of the free plant's A would instead
    give the elastic block of the mechanism with free carts.)
    """
    base = np.array(x_carts, float)
    n, m = model.n, 2 + model.n
    base[m:m + 2] = 0.0
    accel = np.r_[m:m + 2]

    def rhs(z):
        x = base.copy()
        x[2:m] = z[:n]
        x[m + 2:] = z[n:]
        d0 = model.state_derivative(x, (0.0, 0.0), f_ee)
        G = np.column_stack([model.state_derivative(x, e, f_ee) - d0 for e in np.eye(2)])
        F = np.linalg.solve(G[accel], -d0[accel])
        d = d0 + G @ F
        return np.concatenate([d[2:m], d[m + 2:]])

    return rhs


def locked_cart_eigenvalues(model: RobotModel, x0, eps: float = 1e-6) -> np.ndarray:
    """Eigenvalues [rad/s] of the plant linearized at rest with both carts locked at x0."""
    rhs = locked_cart_rhs(model, x0)
    keep = elastic_indices(model)
    z0 = np.asarray(x0, float)[keep]
    dim = z0.size
    A = np.empty((dim, dim))
    for i in range(dim):
        dz = np.zeros(dim)
        dz[i] = eps
        A[:, i] = (rhs(z0 + dz) - rhs(z0 - dz)) / (2 * eps)
    return np.linalg.eigvals(A)


def locked_cart_eigenfrequencies(model: RobotModel, x0) -> np.ndarray:
    """Undamped natural frequencies [Hz] with both carts locked, ascending, one per mode."""
    lam = locked_cart_eigenvalues(model, x0)
    return np.sort(np.abs(lam[lam.imag > 0])) / (2 * np.pi)


def free_cart_eigenfrequencies(model: RobotModel, x0) -> np.ndarray:
    """Natural frequencies [Hz] of the elastic modes with the carts free (no drive force)."""
    lam = np.linalg.eigvals(linearize(model, x0).A)
    return np.sort(np.abs(lam[lam.imag > 0])) / (2 * np.pi)


def static_ee_deflection(model: RobotModel, x0, f_ee, eps: float = 1e-6) -> np.ndarray:
    """EE displacement [m] from the straight strip under a static EE force, carts locked.

    With the carts (and so the angles) locked the elastic accelerations are
    affine in qe at rest, so one linear solve finds the equilibrium.
    """
    n = model.n
    rhs = locked_cart_rhs(model, x0, f_ee)

    def residual(qe):
        return rhs(np.concatenate([qe, np.zeros(n)]))[n:]

    r0 = residual(np.zeros(n))
    K = np.column_stack([(residual(eps * e) - residual(-eps * e)) / (2 * eps) for e in np.eye(n)])
    qe = np.linalg.solve(K, -r0)
    x_rest = np.array(x0, float)
    x_rest[2:2 + n] = 0.0
    x_rest[2 + n:] = 0.0
    x_bent = x_rest.copy()
    x_bent[2:2 + n] = qe
    return model.ee(model.expand(x_bent)[0])[0] - model.ee(model.expand(x_rest)[0])[0]


def transmission_zeros(plant: LinearPlant) -> np.ndarray:
    """Finite transmission zeros of the square system (A, B, C, D): the
    generalized eigenvalues of the Rosenbrock pencil [[A, B], [C, D]] - s [[I, 0], [0, 0]]."""
    nx, nu = plant.B.shape
    P = np.block([[plant.A, plant.B], [plant.C, plant.D]])
    E = np.zeros_like(P)
    E[:nx, :nx] = np.eye(nx)
    from scipy.linalg import eig  # here: only the transmission zeros need it

    w = eig(P, E, right=False)
    finite = w[np.isfinite(w)]
    # Round-off leaves the infinite ones as huge finite values: keep those of
    # the plant's own scale.
    scale = np.abs(np.linalg.eigvals(plant.A)).max()
    finite = finite[np.abs(finite) < 1e6 * max(scale, 1.0)]
    return finite[np.argsort(finite.real)]


def ee_transmission_zeros(model: RobotModel, x0) -> np.ndarray:
    """Transmission zeros [rad/s] of the cart forces -> EE position at the state x0."""
    return transmission_zeros(linearize(model, x0))
