"""LuGre friction on the prismatic drives (Olsson et al. 1998).

    ż = v − σ0·|v|/g(v)·z,   g(v) = Fc + (Fs − Fc)·exp(−(v/vs)²),
    F = σ0·z + σ1·ż + σ2·v,  the force on the cart is −F.

The bristle state z is stiff (σ0|v|/g reaches 1e4 1/s while sliding), but for
a velocity held over a step its ODE is linear in z with the exact solution

    z(t) = z_ss + (z0 − z_ss)·exp(−a·t),   a = σ0|v|/g(v),   z_ss = v/a,

so :func:`lugre_advance` is exact and stable for any step size.

Reported force of a step: the *average* of the force over the step with the
velocity held, see :func:`lugre_step`. A co-simulation master holds the
friction output over a communication step, so the plant receives exactly the
impulse the bristle model transmits over that step (friction stepped before
the plant, the average is the plant's force for the same interval). The
average depends on the velocity held over the step, not on a velocity set
after it: the step output has no direct feedthrough. Before the first step
there is no interval to average over, and the instantaneous force
:func:`lugre_force` (which does depend on v) is reported.

Everything here is scalar ``math`` on plain floats: for the two drives a
Python loop over floats is much faster than numpy on arrays of two (measured
here: ``LuGre.step`` 3.8 µs for both drives, the same update written with
numpy ufuncs on length-2 arrays 29 µs).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

from ...cosim.errors import UserError

_REAL_NAMES = ("sigma0", "sigma1", "sigma2", "Fc", "Fs", "vs")


@dataclass(frozen=True)
class LuGreParameters:
    """The LuGre parameters of one drive (SI units)."""

    sigma0: float  # bristle stiffness [N/m]
    sigma1: float  # bristle damping [N·s/m]
    sigma2: float  # viscous friction [N·s/m]
    Fc: float  # Coulomb force [N]
    Fs: float  # static (stiction) force [N]
    vs: float  # Stribeck velocity [m/s]
    enabled: bool

    def __post_init__(self) -> None:
        for name in _REAL_NAMES:
            value = getattr(self, name)
            if not math.isfinite(value):
                raise UserError(f"LuGre parameter {name} = {value} is not a finite number")
        if self.sigma0 <= 0 or self.Fc <= 0 or self.Fs < self.Fc or self.vs <= 0:
            raise UserError("LuGre parameters need sigma0 > 0, 0 < Fc <= Fs and vs > 0 "
                            f"(got sigma0={self.sigma0}, Fc={self.Fc}, Fs={self.Fs}, vs={self.vs})")
        if self.sigma1 < 0 or self.sigma2 < 0:
            raise UserError(f"LuGre damping must not be negative (sigma1={self.sigma1}, sigma2={self.sigma2})")

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> "LuGreParameters":
        """From ``{name: value}`` as read from a .ssv file; other names are ignored."""
        missing = [name for name in _REAL_NAMES + ("enabled",) if name not in values]
        if missing:
            raise UserError(f"LuGre friction: missing parameter(s) {', '.join(missing)}")
        try:
            reals = {name: float(_plain(values[name])) for name in _REAL_NAMES}
        except (TypeError, ValueError) as exc:
            raise UserError(f"LuGre friction: bad parameter value ({exc})") from None
        return cls(**reals, enabled=_as_bool(_plain(values["enabled"]), "enabled"))


def _plain(value: Any) -> Any:
    # A parameter reader may hand over objects with a .value (ssp.model.ParameterValue).
    return getattr(value, "value", value)


def _as_bool(value: Any, name: str) -> bool:
    if isinstance(value, bool):
        return value
    if value in (0, 1):
        return bool(value)
    if isinstance(value, str) and value.lower() in ("true", "false"):
        return value.lower() == "true"
    raise UserError(f"LuGre friction: parameter {name} must be a Boolean, got {value!r}")


def stribeck(v: float, p: LuGreParameters) -> float:
    """g(v): the steady-state friction magnitude without the viscous part [N]."""
    r = v / p.vs
    return p.Fc + (p.Fs - p.Fc) * math.exp(-r * r)


def lugre_force(z: float, v: float, p: LuGreParameters) -> float:
    """The instantaneous friction force F(z, v) [N] (the force on the cart is −F)."""
    if not p.enabled:
        return 0.0
    zdot = v - p.sigma0 * abs(v) / stribeck(v, p) * z
    return p.sigma0 * z + p.sigma1 * zdot + p.sigma2 * v


def lugre_advance(z: float, v: float, h: float, p: LuGreParameters) -> float:
    """The bristle state after a step h with v held: exact, for any h ≥ 0."""
    return lugre_step(z, v, h, p)[1]


def lugre_step(z: float, v: float, h: float, p: LuGreParameters) -> tuple[float, float]:
    """One step h > 0 with v held: (average of F over the step, z at its end).

    With φ = 1 − exp(−a·h), z1 = z0 + (z_ss − z0)·φ, the mean of z is
    z_ss + (z0 − z_ss)·φ/(a·h) and the mean of ż is (z1 − z0)/h. expm1 keeps
    φ accurate when a·h is tiny (v near zero); v = 0 freezes z exactly.
    """
    if not p.enabled:
        return 0.0, z
    if v == 0.0:
        return p.sigma0 * z, z
    g = stribeck(v, p)
    ah = p.sigma0 * abs(v) / g * h
    z_ss = math.copysign(g / p.sigma0, v)
    phi = -math.expm1(-ah)
    dz = (z_ss - z) * phi
    z_mean = z_ss + (z - z_ss) * (phi / ah)
    return p.sigma0 * z_mean + p.sigma1 * dz / h + p.sigma2 * v, z + dz


class LuGre:
    """LuGre friction of several drives (two for the robot) with explicit bristle states.

    ``step(v, h)`` advances every drive over a step with its velocity held and
    returns the step-average force *on the carts* (−F, opposing the motion)
    together with the new states. ``force_on_cart(v)`` is the instantaneous
    force for the current states, the output before any step has been taken.
    """

    def __init__(self, parameters: LuGreParameters | Sequence[LuGreParameters], n_drives: int = 2,
                 z0: Sequence[float] | None = None) -> None:
        if isinstance(parameters, LuGreParameters):
            parameters = (parameters,) * n_drives
        self.parameters = tuple(parameters)
        self._any_enabled = any(p.enabled for p in self.parameters)
        if len(self.parameters) != n_drives:
            raise UserError(f"LuGre: {len(self.parameters)} parameter sets for {n_drives} drives")
        self.z = [0.0] * n_drives if z0 is None else [float(value) for value in z0]
        if len(self.z) != n_drives:
            raise UserError(f"LuGre: {len(self.z)} initial states for {n_drives} drives")

    def step(self, v: Sequence[float], h: float) -> tuple[list[float], list[float]]:
        """Advance by h > 0 with v held: (step-average force on each cart [N], new z)."""
        if not h > 0.0:
            raise ValueError(f"LuGre.step: step size must be positive, got {h}")
        z = self.z
        if not self._any_enabled:  # what the loop below gives (-0.0 each), at every step of a disabled block
            return [-0.0] * len(z), list(z)
        forces = [0.0] * len(z)
        for i, p in enumerate(self.parameters):
            force, z[i] = lugre_step(z[i], float(v[i]), h, p)
            forces[i] = -force
        return forces, list(z)

    def force_on_cart(self, v: Sequence[float]) -> list[float]:
        """The instantaneous force on each cart for the current states [N]."""
        return [-lugre_force(z, float(vi), p) for z, vi, p in zip(self.z, v, self.parameters)]

    def get_state(self) -> tuple[float, ...]:
        return tuple(self.z)

    def set_state(self, state: Sequence[float]) -> None:
        if len(state) != len(self.z):
            raise ValueError(f"LuGre.set_state: {len(state)} values for {len(self.z)} drives")
        self.z = [float(value) for value in state]
