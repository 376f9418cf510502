"""Loading the compiled kernel (model/kernel/robot_kernel.c, disturbance_filter.c, tracking_law.c, ...) with ctypes.

The kernel is built when the package is installed (setup.py) and travels as a
plain shared object inside the FMUs, so a host Python without flexlambda can
load it too. Every entry point takes raw array addresses: arguments are
converted once per call without ndpointer checks, which keeps a call at about
a microsecond.
"""
from __future__ import annotations

import ctypes
from pathlib import Path

_here = Path(__file__).resolve().parent
_lib = None
# the blocks' struct sizes the kernel reports (kernel/robot_blocks.h), for buffers and the ctypes mirrors
SIZES = ("controller_size", "controller_settings_size", "controller_state_bytes", "estimator_size",
         "estimator_state_bytes", "sensors_size", "sensors_state_bytes", "sensor_settings_size", "load_settings_size",
         "kf_size", "kf_state_bytes", "lugre_drives_size")


def kernel_path() -> Path:
    """The kernel's shared object next to this module."""
    found = sorted(_here.glob("_robot_kernel*.so")) + sorted(_here.glob("_robot_kernel*.pyd"))
    if not found:
        raise ImportError(
            f"the compiled robot kernel is missing in {_here}; reinstall the package (pip install -e .)")
    return found[0]


def load() -> ctypes.CDLL:
    global _lib
    if _lib is None:
        lib = ctypes.CDLL(str(kernel_path()))
        P, I, D, S = ctypes.c_void_p, ctypes.c_int, ctypes.c_double, ctypes.c_size_t
        signatures = {
            "lr_nparam": ([], I),
            "lr_nmax": ([], I),
            "lr_assemble": ([P, D, D, P], I),
            "lr_constraint": ([P, P, P, P, P, P], I),
            "lr_ee": ([P, P, P, P, P, P], I),
            "lr_strain": ([P, P], D),
            "lr_mass_force": ([P, P, P, P, P], I),
            "lr_reduced": ([P, P, P, P, P, P, P, P], I),
            "lr_accel": ([P, P, P, P, P, P], I),
            "lr_expand": ([P, P, P, P], I),
            "lr_plant_rhs": ([P, P, P, P, P], I),
            "lr_plant_step": ([P, P, P, P, D, I], I),
            "lr_plant_outputs": ([P, P, P, P, P, P], I),
            "lr_servo": ([P, P, P, P, P, P, P, P, P, P, P], I),
            "lr_servo_batch": ([P, I, P, P, P, P, P, P, P, P, P], I),
            "lr_rigid_ee_batch": ([P, I, P, P, P], I),
            "lr_true_disturbance_batch": ([P, I, P, P, P, P], I),
            "lr_actuated_disturbance_batch": ([P, I, P, P, P, P], I),
            "lr_nlc_law": ([P, P, P, P, P, P], I),
            "lr_fl_law": ([P, P, P, D, D, P], I),
            "lr_nlc_dob_law": ([P, P, P, P, P, P], I),
            "lr_momentum_correct": ([P, P, P], I),
            "lr_momentum_commit": ([P, P, P], I),
            "lr_load_reference": ([P, P, P, P, P, P], I),
            # the blocks (kernel/robot_blocks.h)
            "lr_error_text": ([I], ctypes.c_char_p),
            "lr_blob_check": ([P, S], I),
            "lr_sensors_init": ([P, P, P, I], I),
            "lr_sensors_ideal": ([P, P, P, P], None),
            "lr_sensors_read": ([P, D, P, P, P], I),
            "lr_gaussian": ([ctypes.c_uint64, I, ctypes.c_int64], D),
            "lr_load_force": ([P, D, P], None),
            "lr_load_mean": ([P, D, D, P], I),
            "lr_coupled_span": ([P, P, P, P, P, P, P, P, P, ctypes.c_long, I, D, I, P, P, P], I),
            # the LuGre friction (fmus/c/LuGreFriction/sources/lugre.c, kernel/friction_drives.c)
            "lugre_stribeck": ([D, P], D),
            "lugre_force": ([D, D, P], D),
            "lugre_step": ([D, D, D, P, P, P], None),
            "lr_lugre_drives_step": ([P], None),
            "lr_estimator_init": ([P, P, P, P, P, I, D, I], I),
            "lr_estimator_estimate": ([P, P, P, P], I),
            "lr_estimator_commit": ([P, P], None),
            "lr_controller_init": ([P, P, P, S], I),
            "lr_controller_sample": ([P, ctypes.c_long, D, P, P, P, P, P, P], I),
            "lr_controller_update": ([P, ctypes.c_long, D, P, P, P, P, P], I),
            "lr_controller_desired": ([P, D, P], None),
            "lr_trajectory_path": ([P, D, P], None),
            "lr_controller_state_ptr": ([P], P),
            "lr_controller_estimator": ([P], P),
            "lr_controller_kf": ([P], P),
            # nlc-kf's filter (kernel/disturbance_filter.c)
            "lr_kf_init": ([P, P, P, P, P, P, P, I, D], I),
            "lr_kf_reset": ([P], None),
            "lr_kf_set_rest": ([P, P], None),
            "lr_kf_set_delay": ([P, I], I),
            "lr_kf_estimate": ([P, P, P, P, D, P, P], I),
            "lr_kf_map": ([P, P, P], I),
            "lr_kf_applied": ([I, P, P, P, P, P], I),
            "lr_kf_state_ptr": ([P], P),
            "lr_estimator_state_ptr": ([P], P),
            "lr_sensors_state_ptr": ([P], P),
            **{f"lr_{name}": ([], S) for name in SIZES},
            "lr_kf_correct": ([P, P, P], I),  # kernel/disturbance_filter.c
            "lr_tracking_law": ([I, I, P, P, P, P, P, P, P, P, D, P], I),  # kernel/tracking_law.c
        }
        for name, (args, res) in signatures.items():
            fn = getattr(lib, name)
            fn.argtypes = args
            fn.restype = res
        _lib = lib
    return _lib


class KernelError(ValueError):
    """A block of the kernel refused (its LR_E_* code and line)."""

    def __init__(self, code: int, where: str):
        self.code = code
        super().__init__(f"{where}: {load().lr_error_text(code).decode()}")


def size(name: str) -> int:
    """A struct's size in bytes as the kernel reports it (a name of SIZES)."""
    return int(getattr(load(), f"lr_{name}")())


def block_buffer(name: str):
    """A zeroed, 8-byte aligned buffer for one block of the kernel (numpy allocations are)."""
    import numpy as np

    return np.zeros((size(name) + 7) // 8, dtype=np.float64)


def address(array) -> int:
    """The data address of a C-contiguous float64 array (kept alive by the caller)."""
    return array.ctypes.data
