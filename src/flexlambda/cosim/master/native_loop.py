"""The Jacobi / Gauss-Seidel step loop in compiled code, for systems of FMUs in this process.

Through pythonfmu's C wrapper an FMI call costs about 2 us, of which the
Python loop around it (ctypes, the clock, numpy's take and slice assignment)
added as much again, eleven times per step for the robot. ``kernel/exchange_loop.c``
makes the same calls in the same order with the same arithmetic, so its
results are bit-identical to ``algorithms._exchange_loop``; the Python side
only fills one struct per component and runs the loop in chunks, recording
straight into the recorder's buffer (``native_rows``).

It is used when every component exposes its FMI function pointers
(``Component.native_calls``), the algorithm is Jacobi or Gauss-Seidel and the
observer (if any) offers ``native_rows``; otherwise, or with
``FLEXLAMBDA_NATIVE_LOOP=0``, the Python loop runs. The library is loaded as a
``PyDLL``: the GIL stays held during a chunk, since a pythonfmu FMU takes it
for every call anyway (and releasing it in between costs 0.25 us a call).
"""
from __future__ import annotations

import ctypes
import os
from pathlib import Path

import numpy as np

_here = Path(__file__).resolve().parent
_library = None
CHUNK = 1000  # steps per call into the loop (the Python side records nothing itself; this bounds Ctrl-C latency)
# fx_failure.call (the enum in exchange_loop.c)
FX_SET, FX_DO_STEP, FX_GET, FX_TERMINATE = 1, 2, 3, 4


def _data(array: np.ndarray) -> int:
    """The address of a contiguous array's data: ``array.ctypes.data`` without its 3 us object
    (a run's set-up takes a dozen)."""
    try:
        return ctypes.addressof(ctypes.c_char.from_buffer(array))
    except (TypeError, ValueError):  # read-only or empty: no writable buffer to export
        return array.ctypes.data


class NativeComponent(ctypes.Structure):
    _fields_ = [("instance", ctypes.c_void_p),
                ("do_step", ctypes.c_void_p), ("get_real", ctypes.c_void_p), ("set_real", ctypes.c_void_p),
                ("fmi3", ctypes.c_int), ("multiple", ctypes.c_int),
                ("n_in", ctypes.c_size_t), ("in_vrs", ctypes.c_void_p), ("in_index", ctypes.c_void_p),
                ("in_factor", ctypes.c_void_p), ("in_offset", ctypes.c_void_p), ("in_plain", ctypes.c_int),
                ("in_buffer", ctypes.c_void_p),
                ("n_out", ctypes.c_size_t), ("out_vrs", ctypes.c_void_p), ("out_start", ctypes.c_size_t),
                ("set_s", ctypes.c_double), ("do_step_s", ctypes.c_double), ("get_s", ctypes.c_double),
                ("calls", ctypes.c_long),
                ("set_ticks", ctypes.c_ulonglong), ("do_step_ticks", ctypes.c_ulonglong),
                ("get_ticks", ctypes.c_ulonglong)]


class NativeFailure(ctypes.Structure):
    _fields_ = [("call", ctypes.c_int), ("component", ctypes.c_int), ("status", ctypes.c_int),
                ("time", ctypes.c_double)]


def library_path() -> Path | None:
    found = sorted(_here.glob("_exchange_loop*.so")) + sorted(_here.glob("_exchange_loop*.pyd"))
    return found[0] if found else None


def load():
    """The compiled loop, or None when it was not built (the Python loop then runs)."""
    global _library
    if _library is None:
        path = library_path()
        if path is None:
            return None
        lib = ctypes.PyDLL(str(path))
        P = ctypes.c_void_p
        lib.fx_run.argtypes = [P, ctypes.c_int, P, ctypes.c_int, ctypes.c_double, ctypes.c_double, ctypes.c_long,
                               ctypes.c_long, P, ctypes.c_size_t, P, P]
        lib.fx_run.restype = ctypes.c_long
        lib.fx_watchdog_start.argtypes = [ctypes.c_int, ctypes.c_double, ctypes.c_char_p, ctypes.c_char_p,
                                          ctypes.c_char_p]
        lib.fx_watchdog_start.restype = ctypes.c_int
        lib.fx_watchdog_taken.argtypes = lib.fx_watchdog_stop.argtypes = []
        lib.fx_watchdog_taken.restype = lib.fx_watchdog_stop.restype = None
        _library = lib
    return _library


def enabled() -> bool:
    return os.environ.get("FLEXLAMBDA_NATIVE_LOOP", "1") != "0"


class NativeLoop:
    """One system's components as C structs; ``run`` steps them like ``_exchange_loop``."""

    def __init__(self, system, plan, jacobi: bool, step: float, start: float, observer):
        self.library = load()
        self.y, self.jacobi, self.step, self.start = system.y, jacobi, step, start
        self.timings = [entry.timing for entry in plan]
        self.components = [entry.component for entry in plan]
        self.calls = [component.native_calls() for component in self.components]
        self.structs = (NativeComponent * len(plan))()
        self._keep = []  # the arrays the structs point into
        for struct, entry, calls in zip(self.structs, plan, self.calls):
            component, writer, index, factor, offset = entry.component, entry.writer, entry.index, entry.factor, \
                entry.offset
            buffer, plain, k, out, reader = entry.buffer, entry.plain, entry.multiple, entry.out, entry.reader
            struct.instance, struct.fmi3 = calls.instance, int(calls.fmi3)
            struct.do_step, struct.get_real, struct.set_real = calls.do_step, calls.get_real, calls.set_real
            struct.multiple = k
            in_vrs = np.array(system.couplings[entry.name].input_vrs, dtype=np.uint32)
            if writer is not None and len(in_vrs):
                index = np.ascontiguousarray(index, dtype=np.intp)
                factor, offset = np.ascontiguousarray(factor, float), np.ascontiguousarray(offset, float)
                in_buffer = buffer if buffer is not None else np.zeros(len(in_vrs))
                struct.n_in = len(in_vrs)
                struct.in_vrs, struct.in_index = _data(in_vrs), _data(index)
                struct.in_factor, struct.in_offset = _data(factor), _data(offset)
                struct.in_plain, struct.in_buffer = int(plain), _data(in_buffer)
                self._keep += [in_vrs, index, factor, offset, in_buffer]
            out_vrs = np.array([component.variables[o].value_reference for o in system.outputs[entry.name]],
                               dtype=np.uint32)
            if reader is not None and len(out_vrs):
                struct.n_out, struct.out_vrs, struct.out_start = len(out_vrs), _data(out_vrs), out.start
                self._keep.append(out_vrs)
        self.failure = NativeFailure()
        self.observer = observer if observer is not None and hasattr(observer, "native_rows") else None
        self.record = (np.ascontiguousarray(observer.index, dtype=np.intp) if self.observer is not None
                       else np.zeros(0, dtype=np.intp))

    def run(self, first: int, count: int) -> int:
        """Steps first .. first + count - 1; returns how many completed (raises on a failure)."""
        rows = self.observer.native_rows(first + 1, count).ctypes.data if self.observer is not None else None
        done = self.library.fx_run(ctypes.addressof(self.structs), len(self.structs), self.y.ctypes.data,
                                   int(self.jacobi), self.start, self.step, first, count,
                                   self.record.ctypes.data, len(self.record), rows,
                                   ctypes.byref(self.failure))
        self.completed = done
        if self.observer is not None:
            self.observer.native_recorded(first + 1 + done)
        if done < count:
            raise self._error()
        return done

    def _error(self):
        """The ComponentError the Python loop raises for the same failure (same words)."""
        f = self.failure
        calls = self.calls[f.component]
        if f.call == FX_TERMINATE:
            return calls.fail("fmi3DoStep", f"at t={f.time:g} asked to terminate the simulation")
        status = calls.label(f.status)
        if f.call == FX_DO_STEP:
            h = self.step * self.structs[f.component].multiple
            return calls.fail("doStep", f"at t={f.time:g} (step {h:g}) failed with status {status}")
        return calls.fail("setReal" if f.call == FX_SET else "getReal", f"failed with status {status}")

    def flush_timing(self) -> None:
        """Add the accumulated times to the statistics (once, also after a failure)."""
        for struct, timing in zip(self.structs, self.timings):
            timing.set_s += struct.set_s
            timing.doStep_s += struct.do_step_s
            timing.get_s += struct.get_s
            timing.calls += struct.calls
            struct.set_s = struct.do_step_s = struct.get_s = 0.0
            struct.calls = 0
