"""The C controller block (model/kernel/controller_block.c) from Python: one instance, its calls, its state.

The controllers (control/controllers.py) build the settings and the blob and
call this once per sample; everything a sample computes is the kernel's.
"""
from __future__ import annotations

import ctypes

import numpy as np

from ..model import native
from ..model.block_structs import ControllerSettings, ControllerState, FieldViews, state_view
from .blob import aligned

OFF_SAMPLE = -104  # LR_E_OFF_SAMPLE


class ControllerBlock:
    """An lr_controller on its settings and blob (both kept alive here)."""

    def __init__(self, settings: ControllerSettings, blob: bytes, nq: int, ahead_time: float = 0.0):
        """``ahead_time`` [s]: the actuation delay the blob's meta gives, for which the block computes
        t + ahead_time (where the caller interpolates the reference)."""
        self._lib = lib = native.load()
        self.ahead_time = ahead_time
        self.settings = settings
        self.blob = blob
        self._blob = aligned(blob)
        self._buffer = native.block_buffer("controller_size")
        self.address = native.address(self._buffer)
        err = lib.lr_controller_init(self.address, ctypes.addressof(settings), native.address(self._blob), len(blob))
        if err:
            raise native.KernelError(err, "controller")
        self.state_address = lib.lr_controller_state_ptr(self.address)
        self.state = state_view(ControllerState, self.state_address)
        self._views = FieldViews(self.state)
        self.state_bytes = ctypes.sizeof(ControllerState)
        self.estimator_address = lib.lr_controller_estimator(self.address)
        # inputs and outputs, one buffer each: a sample copies into them and calls once
        self._x = np.zeros(2 * nq)
        self._q, self._qd = self._x[:nq], self._x[nq:]
        self._y = np.zeros(6)
        self._ref = np.zeros(3 * nq)
        self._out = np.zeros(4)
        a = native.address
        self._sample_fn, self._update_fn = lib.lr_controller_sample, lib.lr_controller_update
        self._sample_args = (a(self._y), a(self._q), a(self._qd), a(self._out), a(self._out) + 16)
        self._update_args = (a(self._q), a(self._qd), a(self._out), a(self._out) + 16)
        self._ref_address = a(self._ref)
        self._desired_fn = lib.lr_controller_desired
        self._desired = np.zeros(3)
        self._desired_address = a(self._desired)

    def sample(self, k: int, t: float, y, q, qd, reference) -> np.ndarray:
        """u (2) of sample k at t; ``reference(t)`` gives [q_d, q_d', q_d''] where t is no sample instant."""
        if y is not None:
            self._y[:] = y
        if q is not None:
            self._q[:] = q
            self._qd[:] = qd
        return self._call(self._sample_fn, self._sample_args, k, t, reference)

    def update(self, k: int, t: float, q, qd, reference) -> np.ndarray:
        """The law alone on (q, qd) at sample k (the estimator untouched)."""
        self._q[:] = q
        self._qd[:] = qd
        return self._call(self._update_fn, self._update_args, k, t, reference)

    def _call(self, fn, args, k: int, t: float, reference) -> np.ndarray:
        """The kernel call at sample k, given the reference only where the block asks for it (t off the
        sample instants); u (2)."""
        err = fn(self.address, k, t, None, *args)
        if err == OFF_SAMPLE:
            self._ref[:] = reference(t + self.ahead_time)  # the instant the block computes for (its actuation delay)
            err = fn(self.address, k, t, self._ref_address, *args)
        if err:
            raise native.KernelError(err, f"controller at t = {t:.6g} s")
        return self._out[:2].copy()

    def desired(self, t: float) -> tuple[float, float, float]:
        self._desired_fn(self.address, t, self._desired_address)
        return tuple(self._desired.tolist())

    def doubles(self, field: str, start: int = 0, stop: int | None = None) -> np.ndarray:
        """A numpy view of a float array in the state (the kernel updates it in place)."""
        return self._views[field][start:stop]

    def int32(self, field: str) -> np.ndarray:
        """A numpy view (1,) of an int32 in the state."""
        at = self.state_address + getattr(ControllerState, field).offset
        return np.frombuffer((ctypes.c_int32 * 1).from_address(at), np.int32)

    def get_state(self) -> bytes:
        return ctypes.string_at(self.state_address, self.state_bytes)

    def set_state(self, state: bytes) -> None:
        if len(state) != self.state_bytes:
            raise ValueError(f"controller state: {len(state)} bytes, this kernel's has {self.state_bytes}")
        ctypes.memmove(self.state_address, state, self.state_bytes)
