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

The update is the C one of ``fmus/c/LuGreFriction/sources/lugre.c``, which
the native FMUs link and the kernel carries (kernel/friction_drives.c: both
drives in one call); this module is its Python face, as robot.py is the
kernel's model's. The parameters' checks with their messages are here.
"""
from __future__ import annotations

import ctypes
import functools
import math
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

from ...cosim.errors import UserError
from . import native
from .block_structs import DRIVES_MAX, LuGreDrive, LuGreDrives, check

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


@functools.lru_cache(maxsize=64)
def _drive(p: LuGreParameters) -> LuGreDrive:
    """p as lugre.h's LuGreParameters (kept: the kernel reads it at its address)."""
    check()
    return LuGreDrive(p.sigma0, p.sigma1, p.sigma2, p.Fc, p.Fs, p.vs, int(p.enabled))


_out = (ctypes.c_double * 2)()
_out_addresses = (ctypes.addressof(_out), ctypes.addressof(_out) + ctypes.sizeof(ctypes.c_double))


def stribeck(v: float, p: LuGreParameters) -> float:
    """g(v): the steady-state friction magnitude without the viscous part [N]."""
    return native.load().lugre_stribeck(float(v), ctypes.addressof(_drive(p)))


def lugre_force(z: float, v: float, p: LuGreParameters) -> float:
    """The instantaneous friction force F(z, v) [N] (the force on the cart is −F)."""
    return native.load().lugre_force(float(z), float(v), ctypes.addressof(_drive(p)))


def lugre_advance(z: float, v: float, h: float, p: LuGreParameters) -> float:
    """The bristle state after a step h with v held: exact, for any h ≥ 0."""
    return lugre_step(z, v, h, p)[1]


def lugre_step(z: float, v: float, h: float, p: LuGreParameters) -> tuple[float, float]:
    """One step h > 0 with v held: (average of F over the step, z at its end).

    With φ = 1 − exp(−a·h), z1 = z0 + (z_ss − z0)·φ, the mean of z is
    z_ss + (z0 − z_ss)·φ/(a·h) and the mean of ż is (z1 − z0)/h. expm1 keeps
    φ accurate when a·h is tiny (v near zero); v = 0 freezes z exactly.
    """
    native.load().lugre_step(float(z), float(v), float(h), ctypes.addressof(_drive(p)), *_out_addresses)
    return _out[0], _out[1]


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
        z0 = [0.0] * n_drives if z0 is None else [float(value) for value in z0]
        if len(z0) != n_drives:
            raise UserError(f"LuGre: {len(z0)} initial states for {n_drives} drives")
        if not 1 <= n_drives <= DRIVES_MAX:
            raise UserError(f"LuGre: {n_drives} drives; the kernel takes 1 to {DRIVES_MAX}")
        check()
        self._n = n_drives
        block = self._block = LuGreDrives()  # the kernel's lr_lugre_drives: parameters, states, velocities
        block.n = n_drives
        for i, p in enumerate(self.parameters):
            block.p[i] = _drive(p)
            block.z[i] = z0[i]
        self._address = ctypes.addressof(block)
        self._step = native.load().lr_lugre_drives_step

    @property
    def z(self) -> list[float]:
        """The bristle states [m]."""
        return self._block.z[:self._n]

    @z.setter
    def z(self, values: Sequence[float]) -> None:
        if len(values) != self._n:
            raise ValueError(f"LuGre: {len(values)} states for {self._n} drives")
        for i, value in enumerate(values):
            self._block.z[i] = float(value)

    @property
    def kernel_block(self) -> int:
        """The address of the drives' kernel block (kernel/friction_drives.h's lr_lugre_drives), whose
        states the kernel advances in place (model/coupled.py)."""
        return self._address

    def step(self, v: Sequence[float], h: float) -> tuple[list[float], list[float]]:
        """Advance by h > 0 with v held: (step-average force on each cart [N], new z)."""
        if not h > 0.0:
            raise ValueError(f"LuGre.step: step size must be positive, got {h}")
        block, n = self._block, self._n
        if not self._any_enabled:  # what the kernel gives (-0.0 each), at every step of a disabled block
            return [-0.0] * n, block.z[:n]
        block.v[:n] = v
        block.h = h
        self._step(self._address)
        return block.force[:n], block.z[:n]

    def force_on_cart(self, v: Sequence[float]) -> list[float]:
        """The instantaneous force on each cart for the current states [N]."""
        return [-lugre_force(z, float(vi), p) for z, vi, p in zip(self.z, v, self.parameters)]

    def get_state(self) -> tuple[float, ...]:
        return tuple(self.z)

    def set_state(self, state: Sequence[float]) -> None:
        if len(state) != self._n:
            raise ValueError(f"LuGre.set_state: {len(state)} values for {self._n} drives")
        self.z = state
