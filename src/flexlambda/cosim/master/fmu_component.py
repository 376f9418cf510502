"""A local FMU (FMI 2.0 or 3.0 co-simulation) behind the ``Component`` interface, over fmpy.

The hot calls of the step loop (doStep, the batched real get/set) go straight
to the ctypes function pointers with value-reference and value buffers built
once, so a step costs a few C calls and no Python list building. Every other
call goes through fmpy's wrappers. A status worse than warning becomes a
``ComponentError`` naming the FMU, the call and the FMU's last log message.

Extracted FMUs are reused by later instances in this process (``EXTRACTIONS``):
the second run of a session unzips nothing; inside ``EXTRACTIONS.kept_in(folder)``
neither does the next process.
"""
from __future__ import annotations

import atexit
import collections
import contextlib
import ctypes
import os
import shutil
import threading
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from ..extraction import (ArchiveError, ExtractionStore, Snapshot, extract_to_temporary, file_digest, snapshot,
                          unchanged)
from ..pythonfmu_compat.wrapper_guard import reset_guard
from .component import Component, ComponentError, NativeCalls
from .fmu_interface import KEPT_NAME, kept_interface, read_interface

_STATUS = ["ok", "warning", "discard", "error", "fatal", "pending"]


def _address(function) -> int:
    """The address of a ctypes function (what a C caller of it needs)."""
    return ctypes.cast(function, ctypes.c_void_p).value


def _status_label(status: int) -> str:
    return _STATUS[status] if 0 <= status < len(_STATUS) else f"illegal status {status}"


# fmpy's logger proxy (which formats the printf-style FMI 2.0 messages) keeps
# one logger for the whole process, so all FMI 2.0 instances share one
# callbacks struct and the messages are routed by instance name.
_LOG_ROUTES: dict[str, "LocalFMU"] = {}
_FMI2_CALLBACKS = None


def _fmi2_callbacks():
    global _FMI2_CALLBACKS
    if _FMI2_CALLBACKS is None:
        from fmpy import calloc, free
        from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                               fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)

        def route(env, instance_name, status, category, message):
            target = _LOG_ROUTES.get(instance_name.decode("utf-8", "replace") if instance_name else "")
            if target is not None:
                target._log(status, message)
        callbacks = fmi2CallbackFunctions()
        callbacks.logger = fmi2CallbackLoggerTYPE(route)
        callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        try:
            from fmpy.logging import addLoggerProxy
            addLoggerProxy(ctypes.byref(callbacks))
        except Exception:
            pass  # messages then arrive unformatted
        _FMI2_CALLBACKS = callbacks
    return _FMI2_CALLBACKS


# pythonfmu 0.7.0's binary keeps a static shared_ptr to its interpreter guard and
# clears it again in an __attribute__((destructor)). When the library is still
# loaded at process exit, that hook runs after the C++ static destructors have
# already freed the guard, and the shared_ptr's reference count is decremented in
# freed heap memory: glibc aborts later ("corrupted double-linked list"). It is
# still loaded at exit because its STB_GNU_UNIQUE symbols make the first copy
# loaded in a process impossible to unload, whatever dlclose does. The library
# exports the reset itself; run while the static is alive, it leaves nothing for
# the two exit-time releases (see flexlambda/cosim/pythonfmu_compat/wrapper_guard.py, point 4). In a
# Python host the guard owns no interpreter, so dropping it has no other effect.


def release_loaded_pythonfmu_binaries() -> int:
    """Release the guard in every pythonfmu binary still mapped in this process.

    For hosts that loaded pythonfmu FMUs without this module (fmpy used
    directly, e.g. in tests): call it once before the interpreter exits. Our
    own FMUs register that for themselves in a Python host (wrapper_guard,
    point 4); this covers third-party pythonfmu FMUs too. The
    first such binary is never unloaded (see wrapper_guard, point 4), so it is
    still there to be reset. Linux only (it reads /proc/self/maps); elsewhere
    it does nothing. Returns how many binaries were reset.
    """
    try:
        with open("/proc/self/maps") as maps:
            paths = {line.split(None, 5)[5].strip() for line in maps if len(line.split(None, 5)) == 6}
    except OSError:
        return 0
    count = 0
    for path in sorted(p for p in paths if p.endswith(".so") and "/binaries/" in p):
        try:
            if reset_guard(ctypes.CDLL(path)):  # the loaded copy: dlopen returns its handle
                count += 1
        except OSError:
            continue
    return count


class ExtractionCache:
    """Extracted FMUs by the hash of the archive's bytes, reused across the instances of this process
    and, inside ``kept_in(folder)``, across processes (``extraction.ExtractionStore``).

    Inside ``kept_in``, an .ssp is read from a kept copy too (``kept_copy``), and
    the FMUs in that copy are known by the hashes recorded when it was unpacked,
    while each is as it was then (size and modification time, the store's own
    test of a copy), so a run reads neither the archive's nor an FMU's bytes twice.

    A folder serves one instance at a time (a second instance of the same FMU
    alive at once gets a folder of its own), goes back to the cache when its
    instance is freed, and is removed when the interpreter exits (a kept one
    stays for the next process). It is taken back only as it was extracted: a
    folder whose files the FMU changed (a file written, removed or rewritten in
    its resources; byte code Python adds in a ``__pycache__`` aside) is removed,
    and the next instance gets a fresh one.

    Safe with pythonfmu 0.7.0's wrapper (cosim/pythonfmu_compat/wrapper_guard.py):
    the slave module is dropped from ``sys.modules`` at every instantiation
    (point 3), so the next one imports it afresh from the same folder, which
    still exists; the binary is reset before every unload (point 4), so the
    next load of the same file, which glibc may hand back without unloading
    it, starts with an empty guard.
    """

    def __init__(self):
        self._lock = threading.Lock()
        self._free: dict[str, list[tuple[str, Snapshot]]] = {}  # digest -> [(folder, its snapshot)]
        self._snapshots: dict[str, Snapshot] = {}  # folder -> the files as extracted
        self._exit_registered = False
        self._store: ExtractionStore | None = None
        self._kept_in_use: dict[str, str | None] = {}  # digest -> the kept folder an instance of this process has
        self._known: dict[str, tuple[list[int], str]] = {}  # file of a kept copy -> (size, mtime) and hash as unpacked

    @contextlib.contextmanager
    def kept_in(self, folder: str | Path):
        """For the duration, FMUs are extracted into ``folder`` and kept there for later processes."""
        previous, self._store = self._store, ExtractionStore(folder)
        try:
            yield
        finally:
            self._store = previous

    @property
    def keeping(self) -> bool:
        """Whether extractions are kept for later processes now (inside ``kept_in``)."""
        return self._store is not None

    def digest(self, filename: str) -> str:
        """The hash of the archive's bytes: read, or recorded for a file of a kept copy still as unpacked,
        or (inside ``kept_in``) recorded by the store for the file as it still is."""
        known = self._known.get(os.path.abspath(filename))
        if known is not None:
            try:
                status = os.stat(filename)
            except OSError:
                status = None
            if status is not None and [status.st_size, status.st_mtime_ns] == known[0]:
                return known[1]
        store = self._store
        digest = store.known_digest(filename) if store is not None else None
        if digest is None:
            digest = file_digest(filename)
            if store is not None:
                store.record_digest(filename, digest)
        return digest

    def kept_copy(self, archive: str | Path) -> str | None:
        """Inside ``kept_in``: the folder of a checked copy of ``archive`` (an .ssp: for reading only) in
        the kept folder, unpacked first if needed, the hashes of its files known; otherwise None."""
        store = self._store
        if store is None:
            return None
        try:
            digest = self.digest(str(archive))
        except OSError:
            return None  # unreadable: the caller's own unpacking says why
        folder = store.acquire(archive, digest, with_digests=True)
        if folder is not None:
            known = {os.path.join(folder, name): state for name, state in store.digests(folder).items()}
            with self._lock:
                self._known.update(known)
        return folder

    def acquire(self, filename: str) -> tuple[str, str]:
        """(folder, digest): a cached extraction of ``filename``, or a new one (our own unpacking: sizes,
        names and integrity checked, cosim/extraction.py; ArchiveError when it is refused)."""
        digest = self.digest(filename)
        store = self._store
        with self._lock:
            free = self._free.get(digest)
            if free:
                return free.pop()[0], digest
            kept = store is not None and digest not in self._kept_in_use
            if kept:
                self._kept_in_use[digest] = None
        if kept:
            folder = None
            try:
                folder = store.acquire(filename, digest)
            finally:
                with self._lock:
                    if folder is None:  # refused (raised), or a store that cannot be written: unpacked below
                        del self._kept_in_use[digest]
                    else:
                        self._kept_in_use[digest] = folder
            if folder is not None:
                return folder, digest
        folder = str(extract_to_temporary(filename, "flexlambda-fmu-"))
        with self._lock:
            self._snapshots[folder] = snapshot(folder)
            if not self._exit_registered:
                atexit.register(self.clear)
                self._exit_registered = True
        return folder, digest

    def beside(self, folder: str, digest: str, name: str) -> Path | None:
        """For a kept copy (``acquire``'s ``folder``, ``digest``) that this process holds: where to keep a
        file ``name`` derived from it (``ExtractionStore.beside``); None for a folder of this process alone."""
        with self._lock:
            kept = self._kept_in_use.get(digest) == folder
        return ExtractionStore.beside(folder, name) if kept else None

    def release(self, folder: str, digest: str) -> None:
        """Back to the cache once its instance is freed, or removed if the FMU changed it."""
        with self._lock:
            if self._kept_in_use.get(digest) == folder:  # checked when it is next taken, by any process
                del self._kept_in_use[digest]
                return
            before = self._snapshots.get(folder)
        if before is not None and unchanged(folder, before):
            with self._lock:
                self._free.setdefault(digest, []).append((folder, before))
            return
        with self._lock:
            self._snapshots.pop(folder, None)
        shutil.rmtree(folder, ignore_errors=True)

    def cached(self) -> list[str]:
        """The folders of this process waiting in the cache."""
        with self._lock:
            return [folder for entries in self._free.values() for folder, _ in entries]

    def clear(self) -> None:
        """Remove every folder this cache extracted for this process alone (at exit; in use or not)."""
        with self._lock:
            folders, self._snapshots, self._free = list(self._snapshots), {}, {}
        for folder in folders:
            shutil.rmtree(folder, ignore_errors=True)


EXTRACTIONS = ExtractionCache()


class LocalFMU(Component):
    """One FMU instance in this process."""

    def __init__(self, name: str, filename: str | Path, unzip_dir: str | Path | None = None):
        self.name = name
        self.filename = str(filename)
        self._unzip_dir = unzip_dir
        self._extraction: str | None = None  # the digest of a folder from EXTRACTIONS
        if unzip_dir is None and EXTRACTIONS.keeping:
            # The kept copy, checked when it was unpacked, is taken now: its modelDescription.xml is
            # read from disk, neither the archive's directory checked nor the FMU's zip opened again.
            self._acquire()
        try:
            kept = self._extraction and EXTRACTIONS.beside(self._unzip_dir, self._extraction, KEPT_NAME)
            # A kept copy's interface was parsed by an earlier process already: its file beside the copy.
            self.header, self.variables, self.capabilities, self.unit_definitions = (
                kept_interface(self._unzip_dir, kept, filename) if kept else
                read_interface(self._unzip_dir if self._extraction is not None else filename, label=filename))
        except BaseException:
            self._give_back()
            raise
        self._fmi3 = self.header.fmi_version.startswith("3")
        # FMI 3.0 enumerations are Int64 variables (get/setInt64); its Int32 ones are the master's Integer.
        self._fmi3_int64_vrs = {v.value_reference for v in self.variables.values()
                                if self._fmi3 and v.type == "Enumeration"}
        self._fmu = None
        self._instance = None
        self._native: NativeCalls | None = None  # set by instantiate
        self._messages: collections.deque[str] = collections.deque(maxlen=4)
        self._keepalive: list[Any] = []  # ctypes buffers and callbacks the C side points into

    # -- errors -----------------------------------------------------------------
    def _fail(self, call: str, detail: str) -> ComponentError:
        last = f" ({self._messages[-1]})" if self._messages else ""
        return ComponentError(f"{self.name}: {call} {detail}{last}")

    def _call(self, call: str, function: Callable, *args):
        try:
            return function(*args)
        except ComponentError:
            raise
        except Exception as exc:
            status = getattr(exc, "status", None)
            detail = (f"failed with status {_status_label(status)}" if status is not None else f"failed: {exc}")
            raise self._fail(call, detail) from None

    def _log(self, status: int, message: bytes) -> None:
        if status >= 1:
            text = message.decode("utf-8", "replace").strip().replace("\n", " ")
            self._messages.append(text)

    # -- life cycle -------------------------------------------------------------
    def instantiate(self) -> None:
        from fmpy.fmi2 import FMU2Slave
        from fmpy.fmi3 import FMU3Slave

        if self._unzip_dir is None:
            self._acquire()
        kwargs = dict(guid=self.header.guid, unzipDirectory=str(self._unzip_dir),
                      modelIdentifier=self.header.model_identifier, instanceName=self.name)
        try:
            self._fmu = (FMU3Slave if self._fmi3 else FMU2Slave)(**kwargs)
        except Exception as exc:
            raise ComponentError(f"{self.name}: cannot load the FMU's binary: {exc}") from None
        if self._fmi3:
            def log3(env, status, category, message):
                self._log(status, message)
            # loggingOn: with it off an FMI 3.0 FMU must not call logMessage at all, not
            # even for an error, and the FMU's message is what makes a failure's one line useful.
            self._call("fmi3InstantiateCoSimulation", self._fmu.instantiate, False, True, False, False, log3)
        else:
            _LOG_ROUTES[self.name] = self
            # loggingOn: some FMUs (pythonfmu's) forward even their error messages only
            # when it is on, and the message is what makes a failure's one line useful.
            self._call("fmi2Instantiate", self._fmu.instantiate, False, _fmi2_callbacks(), True)
        self._instance = self._fmu.component
        prefix = "fmi3" if self._fmi3 else "fmi2"
        self._do_step_c = self._fmu._functions[f"{prefix}DoStep"]
        self._get_real_c = self._fmu._functions["fmi3GetFloat64" if self._fmi3 else "fmi2GetReal"]
        self._set_real_c = self._fmu._functions["fmi3SetFloat64" if self._fmi3 else "fmi2SetReal"]
        # Once per instance: the casts cost microseconds, and a run asks twice.
        self._native = NativeCalls(instance=self._instance, do_step=_address(self._do_step_c),
                                   get_real=_address(self._get_real_c), set_real=_address(self._set_real_c),
                                   fmi3=self._fmi3, fail=self._fail, label=_status_label)
        if self._fmi3:
            self._step_flags = [ctypes.c_bool() for _ in range(3)] + [ctypes.c_double()]
            self._step_refs = [ctypes.byref(f) for f in self._step_flags]

    def setup_experiment(self, start_time: float, stop_time: float | None = None,
                         tolerance: float | None = None) -> None:
        # FMI 3.0 takes these at enterInitializationMode.
        self._experiment = (start_time, stop_time, tolerance)
        if not self._fmi3:
            self._call("fmi2SetupExperiment", self._fmu.setupExperiment, tolerance, start_time, stop_time)

    def enter_initialization_mode(self) -> None:
        if self._fmi3:
            start, stop, tolerance = getattr(self, "_experiment", (0.0, None, None))
            self._call("fmi3EnterInitializationMode", self._fmu.enterInitializationMode, tolerance, start, stop)
        else:
            self._call("fmi2EnterInitializationMode", self._fmu.enterInitializationMode)

    def exit_initialization_mode(self) -> None:
        self._call("exitInitializationMode", self._fmu.exitInitializationMode)

    def do_step(self, current_time: float, step_size: float) -> None:
        if self._fmi3:
            status = self._do_step_c(self._instance, current_time, step_size, True, *self._step_refs)
            if status <= 1 and self._step_flags[1].value:
                raise self._fail("fmi3DoStep", f"at t={current_time:g} asked to terminate the simulation")
        else:
            status = self._do_step_c(self._instance, current_time, step_size, 1)
        if status > 1:
            raise self._fail("doStep", f"at t={current_time:g} (step {step_size:g}) failed with status "
                                       f"{_status_label(status)}")

    def terminate(self) -> None:
        if self._instance is not None:
            self._call("terminate", self._fmu.terminate)

    def free(self) -> None:
        """freeInstance, then unload the library, then give the extracted files back; safe to call twice."""
        fmu, self._fmu, self._instance, self._native = self._fmu, None, None, None
        if _LOG_ROUTES.get(self.name) is self:
            del _LOG_ROUTES[self.name]
        if fmu is not None:
            try:
                # fmpy's freeInstance, written out so the library's statics can be released in between.
                (fmu.fmi3FreeInstance if self._fmi3 else fmu.fmi2FreeInstance)(fmu.component)
                reset_guard(fmu.dll)
                fmu.freeLibrary()
            finally:
                self._keepalive.clear()
        self._give_back()

    def _acquire(self) -> None:
        try:
            self._unzip_dir, self._extraction = EXTRACTIONS.acquire(self.filename)
        except ArchiveError as exc:
            raise ComponentError(f"{self.name}: {exc}") from None

    def _give_back(self) -> None:
        if self._extraction is not None:
            EXTRACTIONS.release(self._unzip_dir, self._extraction)
            self._unzip_dir, self._extraction = None, None

    # -- batched real values (the step loop's path) -------------------------------
    def _raw(self, function) -> Callable:
        """The C function without ctypes argument conversion: called with ready-made ctypes arguments."""
        return ctypes.CFUNCTYPE(ctypes.c_int)(_address(function))

    def _batch_args(self, vrs: Sequence[int]) -> tuple[np.ndarray, tuple]:
        n = len(vrs)
        vr_array = (ctypes.c_uint * n)(*vrs)
        values = np.zeros(n)
        args = (ctypes.c_void_p(self._instance), vr_array, ctypes.c_size_t(n),
                ctypes.c_void_p(values.ctypes.data))
        if self._fmi3:
            args += (ctypes.c_size_t(n),)
        self._keepalive.append((vr_array, values, args))
        return values, args

    def real_reader(self, vrs: Sequence[int]) -> Callable[[], np.ndarray]:
        values, args = self._batch_args(vrs)
        function, fail = self._raw(self._get_real_c), self._fail

        def read() -> np.ndarray:
            status = function(*args)
            if status > 1:
                raise fail("getReal", f"failed with status {_status_label(status)}")
            return values
        return read

    def real_writer(self, vrs: Sequence[int]) -> Callable[[np.ndarray], None]:
        values, args = self._batch_args(vrs)
        function, fail = self._raw(self._set_real_c), self._fail

        def write(new_values: np.ndarray) -> None:
            if new_values is not values:
                values[:] = new_values
            status = function(*args)
            if status > 1:
                raise fail("setReal", f"failed with status {_status_label(status)}")
        write.buffer = values  # the loop may fill this in place and pass it back
        return write

    def native_calls(self) -> NativeCalls | None:
        return self._native

    # -- values -----------------------------------------------------------------
    def get_real(self, vrs: Sequence[int]) -> list[float]:
        return self._call("getReal", self._fmu.getFloat64 if self._fmi3 else self._fmu.getReal, list(vrs))

    def set_real(self, vrs: Sequence[int], values: Sequence[float]) -> None:
        self._call("setReal", self._fmu.setFloat64 if self._fmi3 else self._fmu.setReal, list(vrs),
                   [float(v) for v in values])

    def _fmi3_integer_groups(self, vrs: Sequence[int]) -> list[tuple[bool, list[int]]]:
        """(is Int64, value references) for the enumerations and the Int32 variables among ``vrs``."""
        int64 = [vr for vr in vrs if vr in self._fmi3_int64_vrs]
        int32 = [vr for vr in vrs if vr not in self._fmi3_int64_vrs]
        return [(wide, group) for wide, group in ((True, int64), (False, int32)) if group]

    def get_integer(self, vrs: Sequence[int]) -> list[int]:
        if not self._fmi3:
            return self._call("getInteger", self._fmu.getInteger, list(vrs))
        values = {}
        for wide, group in self._fmi3_integer_groups(vrs):
            getter = self._fmu.getInt64 if wide else self._fmu.getInt32
            values.update(zip(group, self._call("getInteger", getter, group)))
        return [values[vr] for vr in vrs]

    def set_integer(self, vrs: Sequence[int], values: Sequence[int]) -> None:
        if not self._fmi3:
            self._call("setInteger", self._fmu.setInteger, list(vrs), [int(v) for v in values])
            return
        by_vr = dict(zip(vrs, values))
        for wide, group in self._fmi3_integer_groups(vrs):
            self._call("setInteger", self._fmu.setInt64 if wide else self._fmu.setInt32, group,
                       [int(by_vr[vr]) for vr in group])

    def get_boolean(self, vrs: Sequence[int]) -> list[bool]:
        return [bool(v) for v in self._call("getBoolean", self._fmu.getBoolean, list(vrs))]

    def set_boolean(self, vrs: Sequence[int], values: Sequence[bool]) -> None:
        self._call("setBoolean", self._fmu.setBoolean, list(vrs), [bool(v) for v in values])

    def get_string(self, vrs: Sequence[int]) -> list[str]:
        values = self._call("getString", self._fmu.getString, list(vrs))
        return [v.decode("utf-8") if isinstance(v, bytes) else v for v in values]

    def set_string(self, vrs: Sequence[int], values: Sequence[str]) -> None:
        self._call("setString", self._fmu.setString, list(vrs), [str(v) for v in values])

    # -- state ------------------------------------------------------------------
    def _require_state(self, call: str) -> None:
        if not self.capabilities.can_get_and_set_state:
            raise ComponentError(f"{self.name}: cannot {call} (canGetAndSetFMUstate is false)")

    def get_state(self) -> Any:
        self._require_state("get its state")
        return self._call("getFMUstate", self._fmu.getFMUState if self._fmi3 else self._fmu.getFMUstate)

    def set_state(self, state: Any) -> None:
        self._require_state("set its state")
        self._call("setFMUstate", self._fmu.setFMUState if self._fmi3 else self._fmu.setFMUstate, state)

    def free_state(self, state: Any) -> None:
        if self._fmu is not None and state is not None:
            self._call("freeFMUstate", self._fmu.freeFMUState if self._fmi3 else self._fmu.freeFMUstate, state)

    def serialize_state(self, state: Any) -> bytes:
        if not self.capabilities.can_serialize_state:
            return super().serialize_state(state)
        return self._call("serializeFMUstate",
                          self._fmu.serializeFMUState if self._fmi3 else self._fmu.serializeFMUstate, state)

    def deserialize_state(self, data: bytes) -> Any:
        if not self.capabilities.can_serialize_state:
            return super().deserialize_state(data)
        return self._call("deserializeFMUstate",
                          self._fmu.deserializeFMUState if self._fmi3 else self._fmu.deSerializeFMUstate, data)
