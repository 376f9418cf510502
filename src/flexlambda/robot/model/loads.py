"""The external force on the end-effector, paper eq. (19)–(20).

    f_ee(τ) = dir·(A_sin·sin(ω·τ) + A_step·g(τ)),   g(τ) = 1 for t_on ≤ τ ≤ t_off, else 0,

with τ = t − t_m measured from the motion start and f_ee = 0 before it. The
paper's direction is dir = [1, −1], not normalized, so the step alone pushes
with √2 N.

This is a force in the world frame at the EE point. Its generalized force on
the coordinates q is ``J_eeᵀ·f_ee`` with J_ee = ∂x_EE/∂q (2 × n), from
virtual work; the paper's eq. (11) writes the same as d = J·f_ee. The mapping
belongs to the robot model, which owns the Jacobian.

The force and its step mean are the kernel's (model/kernel/loads.c, the same
for the native FMUs); this module reads and checks the parameters.
"""
from __future__ import annotations

import ctypes
import math
from dataclasses import dataclass
from typing import Any, Mapping

from ...cosim.errors import UserError
from . import native
from .block_structs import LoadSettings

_REAL_NAMES = ("A_sin", "omega", "A_step", "t_on", "t_off", "t_m", "dir_x", "dir_y")


@dataclass(frozen=True)
class EEForceParameters:
    """Parameters of eq. (19)–(20) (SI units; times on the paper's axis, from t_m)."""

    A_sin: float  # amplitude of the sine [N]
    omega: float  # its angular frequency [rad/s]
    A_step: float  # height of the step window [N]
    t_on: float  # step window start, measured from the motion start [s]
    t_off: float  # step window end, measured from the motion start [s]
    t_m: float  # motion start on the simulation's time axis [s]
    dir_x: float  # direction (not normalized) [1]
    dir_y: float
    enabled: bool

    def __post_init__(self) -> None:
        for name in _REAL_NAMES:
            value = getattr(self, name)
            if not math.isfinite(value):
                raise UserError(f"EE force parameter {name} = {value} is not a finite number")
        if self.t_off < self.t_on:
            raise UserError(f"EE force: step window ends before it starts (t_on={self.t_on}, t_off={self.t_off})")

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> "EEForceParameters":
        """From ``{name: value}`` as read from a .ssv file; other names are ignored."""
        missing = [name for name in _REAL_NAMES + ("enabled",) if name not in values]
        if missing:
            raise UserError(f"EE force: missing parameter(s) {', '.join(missing)}")
        try:
            reals = {name: float(getattr(values[name], "value", values[name])) for name in _REAL_NAMES}
        except (TypeError, ValueError) as exc:
            raise UserError(f"EE force: bad parameter value ({exc})") from None
        enabled = getattr(values["enabled"], "value", values["enabled"])
        if isinstance(enabled, str) and enabled.lower() in ("true", "false"):
            enabled = enabled.lower() == "true"
        if enabled not in (True, False):  # also accepts 0/1
            raise UserError(f"EE force: parameter enabled must be a Boolean, got {enabled!r}")
        return cls(**reals, enabled=bool(enabled))


# the parameters of the last call, their lr_load_settings' address, the settings, the kernel's two functions
_last: list = [None, 0, None, None, None]


def kernel_settings(p: EEForceParameters) -> LoadSettings:
    """The kernel's lr_load_settings of p."""
    return LoadSettings(p.A_sin, p.omega, p.A_step, p.t_on, p.t_off, p.t_m, p.dir_x, p.dir_y, int(p.enabled))


def _kernel_settings(p: EEForceParameters) -> int:
    """The address of the kernel's lr_load_settings of p (built when p is not the last call's)."""
    if _last[0] is not p:
        settings = kernel_settings(p)
        lib = native.load()
        _last[:] = [p, ctypes.addressof(settings), settings, lib.lr_load_force, lib.lr_load_mean]
    return _last[1]


_force = (ctypes.c_double * 2)()
_force_address = ctypes.addressof(_force)


def ee_force_magnitude(t: float, p: EEForceParameters) -> float:
    """The scalar factor of eq. (19) at simulation time t [N] (0 before the motion start)."""
    plain = LoadSettings(p.A_sin, p.omega, p.A_step, p.t_on, p.t_off, p.t_m, 1.0, 1.0, int(p.enabled))
    native.load().lr_load_force(ctypes.addressof(plain), t, _force_address)
    return _force[0]


def ee_force(t: float, p: EEForceParameters) -> tuple[float, float]:
    """f_ee = (fx, fy) at simulation time t [N] (the kernel's lr_load_force)."""
    address = _kernel_settings(p)  # first: it sets up _last
    _last[3](address, t, _force_address)
    return _force[0], _force[1]


def ee_force_average(t: float, h: float, p: EEForceParameters) -> tuple[float, float]:
    """The mean of f_ee over [t, t + h] [N]: the held force with the same impulse (the kernel's lr_load_mean).

    Analytic: the sine integrates to a difference of cosines, written as a
    product of sines so that it stays accurate for h << 1/omega; the window
    contributes its overlap with the step. h = 0 gives the value at t.
    """
    if h < 0.0:
        raise ValueError(f"ee_force_average: negative step {h}")
    address = _kernel_settings(p)  # first: it sets up _last
    _last[4](address, t, h, _force_address)
    return _force[0], _force[1]
