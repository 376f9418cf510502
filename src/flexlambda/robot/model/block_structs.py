"""ctypes mirrors of the kernel blocks' settings and states (model/kernel/robot_blocks.h).

Python fills the settings and reads the states through these; :func:`check`
compares every mirror's size with what the compiled kernel reports, so a
header change that the mirrors miss fails at load, not with wrong numbers.
"""
from __future__ import annotations

import ctypes

from . import native

NMAX = 8  # LR_NMAX
NQMAX = 4 + NMAX
NXMAX = 2 * (2 + NMAX)
NZMAX = NXMAX + 2
NY = 6
DELAY_MAX = 16  # LR_DELAY_MAX
SENSOR_HISTORY = 256  # LR_SENSOR_HISTORY
DOB_BLOCK = 10
MDOB_BLOCK = 4 + 2 * NQMAX + 2 * (2 + NMAX) + NQMAX
LOAD_BLOCK = 1 + NMAX * NMAX + 2 + NMAX
KF_NMAX = 2  # LR_KF_NMAX
DRIVES_MAX = 4  # LR_DRIVES_MAX
KF_NZMAX = 2 * (2 + KF_NMAX) + 2 + KF_NMAX + 4

KIND_CODES = {"ff": 0, "fl": 1, "nlc": 2, "nlc-dob": 3, "nlc-mdob": 4, "nlc-kf": 5, "lq-kf": 6}  # LR_KIND_*
MEASUREMENT_CODES = {"ideal": 0, "sensors": 1}  # LR_MEAS_*

_D, _I32, _I64 = ctypes.c_double, ctypes.c_int32, ctypes.c_int64


class SensorSettings(ctypes.Structure):
    _fields_ = [("encoder_resolution", _D), ("encoder_velocity_window", _D), ("strain_noise", _D),
                ("noise_seed", ctypes.c_uint64), ("measurement_delay", _D)]


class LoadSettings(ctypes.Structure):
    _fields_ = [(name, _D) for name in ("A_sin", "omega", "A_step", "t_on", "t_off", "t_m", "dir_x", "dir_y")] + [
        ("enabled", ctypes.c_int)]


class LuGreDrive(ctypes.Structure):
    """LuGreParameters of fmus/c/LuGreFriction/sources/lugre.h (model/friction.py's LuGreParameters)."""
    _fields_ = [(name, _D) for name in ("sigma0", "sigma1", "sigma2", "Fc", "Fs", "vs")] + [("enabled", ctypes.c_int)]


class LuGreDrives(ctypes.Structure):
    """lr_lugre_drives of kernel/friction_drives.h."""
    _fields_ = [("n", ctypes.c_int), ("h", _D), ("p", LuGreDrive * DRIVES_MAX), ("z", _D * DRIVES_MAX),
                ("v", _D * DRIVES_MAX), ("force", _D * DRIVES_MAX)]


class ControllerSettings(ctypes.Structure):
    _fields_ = [("kind", ctypes.c_int), ("measurement", ctypes.c_int), ("u_max", _D),
                ("KP", _D * (NQMAX * NQMAX)), ("KD", _D * (NQMAX * NQMAX)), ("H", _D * 4), ("P", _D * 4),
                ("observer_tau", _D), ("load_tau", _D), ("fl_omega", _D), ("fl_zeta", _D)]


class SensorsState(ctypes.Structure):
    _fields_ = [("count", _I32), ("pad", _I32), ("tick", _I64 * SENSOR_HISTORY), ("y", (_D * NY) * SENSOR_HISTORY)]


class EstimatorState(ctypes.Structure):
    _fields_ = [("has_z", _I32), ("pad", _I32), ("z", _D * NZMAX), ("inputs", (_D * 2) * (DELAY_MAX + 1)),
                ("q_hat", _D * NQMAX), ("qd_hat", _D * NQMAX)]


class KfState(ctypes.Structure):
    _fields_ = [("started", _I32), ("pad", _I32), ("z", _D * KF_NZMAX), ("map", _D * (2 * (2 + KF_NMAX))),
                ("z_meas", _D * KF_NZMAX), ("map_meas", _D * (2 * (2 + KF_NMAX))),
                ("inputs", (_D * 2) * (DELAY_MAX + 1)), ("steps", (_D * (2 + KF_NMAX)) * (DELAY_MAX + 1))]


class ControllerState(ctypes.Structure):
    _fields_ = [("u", _D * 2), ("d_hat", _D * 2), ("observer", _D * MDOB_BLOCK), ("load", _D * LOAD_BLOCK),
                ("has_last", _I32), ("pad", _I32), ("estimator", EstimatorState), ("kf", KfState)]


_MIRRORS = {"controller_settings_size": ControllerSettings, "sensor_settings_size": SensorSettings,
            "load_settings_size": LoadSettings, "sensors_state_bytes": SensorsState,
            "estimator_state_bytes": EstimatorState, "controller_state_bytes": ControllerState,
            "kf_state_bytes": KfState, "lugre_drives_size": LuGreDrives}
_checked = False


def check() -> None:
    """Every mirror the size the kernel reports (once per process)."""
    global _checked
    if _checked:
        return
    if native.load().lr_nmax() != NMAX:
        raise ImportError(f"the kernel's NMAX ({native.load().lr_nmax()}) is not the mirrors' ({NMAX})")
    for name, mirror in _MIRRORS.items():
        if ctypes.sizeof(mirror) != native.size(name):
            raise ImportError(f"robot_blocks.h and model/block_structs.py disagree on {mirror.__name__} "
                              f"({native.size(name)} against {ctypes.sizeof(mirror)} bytes)")
    _checked = True


class FieldViews:
    """The float arrays of a kernel struct as numpy views, each made once on first use
    (np.ctypeslib.as_array costs microseconds, and some are read at every sample)."""

    def __init__(self, struct: ctypes.Structure):
        self._struct, self._views = struct, {}

    def __getitem__(self, field: str):
        view = self._views.get(field)
        if view is None:
            import numpy as np

            view = self._views[field] = np.ctypeslib.as_array(getattr(self._struct, field))
        return view


def state_view(mirror, address: int):
    """The struct of type ``mirror`` at ``address`` (the caller keeps the memory alive)."""
    check()
    return mirror.from_address(address)
