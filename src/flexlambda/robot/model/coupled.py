"""The plant with its drives' LuGre friction and the EE load, stepped together in the kernel.

The monolithic reference (study/reference.py) couples them at a substep
finer than its samples. Per substep, with the drive force u held:

    F_fric = LuGre.step(plant.qd[:2], dt)[0]      (friction on; else it keeps its value)
    f_ee   = ee_force_average(t, dt, load)         (load on; else 0)
    plant.advance(dt, u + F_fric, f_ee)

:meth:`CoupledPlant.advance` runs a span of such substeps in one kernel call
(kernel/coupled_span.c) with the same calls in the same order, so it gives
their numbers to the bit (a test checks it) without Python's cost per substep.
"""
from __future__ import annotations

import ctypes

import numpy as np

from . import native
from .block_structs import check
from .friction import LuGre
from .loads import EEForceParameters, kernel_settings
from .plant import Plant


class CoupledPlant:
    """``plant`` with ``friction`` (None: off) and the EE load ``load`` (None: off).

    ``F_fric`` and ``f_ee`` hold the last substep's friction on the carts and
    load (before the first: the friction's instantaneous force, and no load).
    """

    def __init__(self, plant: Plant, friction: LuGre | None, load: EEForceParameters | None):
        check()
        if friction is not None and len(friction.parameters) != 2:
            raise ValueError(f"the coupled plant's friction acts on its 2 carts, not {len(friction.parameters)}")
        self.plant, self.friction = plant, friction
        self.F_fric = np.array(friction.force_on_cart(plant.qd[:2])) if friction is not None else np.zeros(2)
        self.f_ee = np.zeros(2)
        self._u = np.zeros(2)
        self._time = (ctypes.c_double * 1)()
        self._load = kernel_settings(load) if load is not None else None
        address = native.address
        self._fn = native.load().lr_coupled_span
        # the friction's block is the LuGre object's own: the kernel advances its bristles there
        self._args = (*plant.kernel_buffers, friction.kernel_block if friction is not None else None,
                      ctypes.addressof(self._load) if self._load is not None else None, address(self._u))
        self._outs = (address(self.F_fric), address(self.f_ee), ctypes.addressof(self._time))

    def advance(self, start: int, count: int, dt: float, u) -> None:
        """``count`` substeps of dt from substep ``start`` (at t = start dt) with the drive force u held."""
        plant = self.plant
        self._u[0], self._u[1] = u
        self._time[0] = plant.time
        status = self._fn(*self._args, start, count, dt, plant.substeps(dt), *self._outs)
        plant.time = self._time[0]
        if status > 0:
            raise RuntimeError(f"the mechanism cannot close at t = {plant.time + dt:.6g} s")
        if status < 0:
            raise RuntimeError("the mechanism cannot close")
