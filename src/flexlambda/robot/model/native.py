"""Loading the compiled kernel (model/kernel/robot_kernel.c, disturbance_filter.c) with ctypes.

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
        P, I, D = ctypes.c_void_p, ctypes.c_int, ctypes.c_double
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
            "lr_nlc_law": ([P, P, P, P, P, P], I),
            "lr_fl_law": ([P, P, P, D, D, P], I),
            "lr_nlc_dob_law": ([P, P, P, P, P, P], I),
            "lr_momentum_correct": ([P, P, P], I),
            "lr_momentum_commit": ([P, P, P], I),
            "lr_load_reference": ([P, P, P, P, P, P], I),
            "lr_kf_correct": ([P, P, P], I),  # kernel/disturbance_filter.c
        }
        for name, (args, res) in signatures.items():
            fn = getattr(lib, name)
            fn.argtypes = args
            fn.restype = res
        _lib = lib
    return _lib


def address(array) -> int:
    """The data address of a C-contiguous float64 array (kept alive by the caller)."""
    return array.ctypes.data
