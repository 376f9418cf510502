"""A system kept loaded between runs: ``WarmSystem(ssp).cosimulate(**options)``.

A fresh run reads the system, loads every FMU's binary, instantiates it (a
Python FMU imports its whole package there) and frees it all at the end. Many
runs of the same system in one process (a sweep's worker, the paper's study)
need none of that again: the system is read once, each FMU is loaded and
instantiated once, and between two runs it is terminated and reset
(fmi2Reset / fmi3Reset), which brings it back to the state right after
instantiation with its start values; the next run then applies its own
parameters, exactly as a fresh run applies them after fmi2Instantiate. The
run itself is ``run.prepare`` / ``execute`` / ``report`` unchanged, so a warm
run gives the same result, bit for bit, as a fresh ``cosimulate`` of the
same options (tests/cosim/master/test_warm_system.py).

Reset, not a saved FMU state: pythonfmu 0.7.0's fmi2Reset constructs a new
instance of the slave class (its ``initialize``), which is what
fmi2Instantiate did, minus importing the module and loading the binary;
every FMU supports it, while getting and setting a state needs
canGetAndSetFMUstate. An FMU that refuses the reset is freed and
instantiated anew. After a failed run every FMU of the system is freed
(and instantiated anew by the next run): a fault leaves nothing behind.

Only local FMUs stay loaded; a remote component is made for each run, as a
fresh run makes it. ``warm_system(ssp)`` is this process's one WarmSystem per
system file, closed when the interpreter exits.
"""
from __future__ import annotations

import atexit
import dataclasses
import threading
from pathlib import Path

from ..errors import UserError
from ..ssp import SystemStructure, read_system
from .component import ComponentError
from .fmu_component import _LOG_ROUTES, LocalFMU
from .run import Result, execute, prepare, report


class WarmFMU(LocalFMU):
    """A LocalFMU that outlives its run: ``free`` keeps it loaded, the next ``instantiate`` resets it."""

    live = False  # instantiated, and not really freed since

    def instantiate(self) -> None:
        if self.live:
            try:
                self._call("reset", self._fmu.reset)
            except ComponentError:
                self.discard()  # then a fresh instance, as a fresh run gets
            else:
                self._keepalive.clear()  # the last run's batch buffers: its readers are gone
                self._messages.clear()
                if not self._fmi3:  # its messages to it again (a fresh instance of that name in between took them)
                    _LOG_ROUTES[self.name] = self
                return
        super().instantiate()
        self.live = True

    def free(self) -> None:
        """The end of a run: the instance stays for the next one (``discard`` really frees it)."""

    def discard(self) -> None:
        self.live = False
        super().free()


class WarmSystem:
    """One system read once, its local FMUs loaded once, for many runs in this process (not thread-safe:
    one run at a time, as Python FMUs share the interpreter)."""

    def __init__(self, ssp: str | Path):
        self.ssp = str(ssp)
        self._base: SystemStructure = read_system(ssp)  # an .ssp archive stays extracted until close()
        self._fmus: dict[tuple[str, str], WarmFMU] = {}
        self.runs = 0

    def spec(self) -> SystemStructure:
        """A copy of the system for one run: its scenario and replacements change the copy only."""
        base = self._base
        if base is None:
            raise UserError(f"{self.ssp}: the warm system was closed")
        return dataclasses.replace(base, components={n: dataclasses.replace(c) for n, c in base.components.items()},
                                   parameter_bindings=list(base.parameter_bindings), units=dict(base.units),
                                   _tempdir=None)

    def factory(self, cspec):
        """The components of a run: the loaded FMU of this component and file, loaded on first use."""
        from .system import make_component

        if cspec.is_remote:
            return make_component(cspec)
        key = (cspec.name, str(cspec.source))
        fmu = self._fmus.get(key)
        if fmu is None:
            if not Path(cspec.source).is_file():
                raise UserError(f"component {cspec.name!r}: FMU not found: {cspec.source}")
            try:
                fmu = WarmFMU(cspec.name, cspec.source)
            except ComponentError as exc:
                raise UserError(str(exc)) from None
            self._fmus[key] = fmu
        return fmu

    def cosimulate(self, ssp: str | Path | None = None, **options) -> Result:
        """``run.cosimulate(self.ssp, **options)`` on the loaded FMUs (``ssp``: the name the summary gives
        the system, e.g. the path as the caller wrote it; the system is this one whatever it says)."""
        if options.get("isolate"):
            raise UserError("--isolate runs components in processes of their own; a warm system keeps them here")
        prepared = prepare(ssp if ssp is not None else self.ssp, warm=self, **options)
        execution = execute(prepared)
        if execution.error is not None:
            self.cool()
        self.runs += 1
        return report(prepared, execution)

    def cool(self) -> None:
        """Free every loaded FMU (the next run instantiates them anew)."""
        for fmu in self._fmus.values():
            fmu.discard()

    def close(self) -> None:
        self.cool()
        self._fmus.clear()
        if self._base is not None:
            self._base.close()
            self._base = None

    def __enter__(self) -> "WarmSystem":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


_SYSTEMS: dict[str, WarmSystem] = {}
_LOCK = threading.Lock()


def warm_system(ssp: str | Path) -> WarmSystem:
    """This process's WarmSystem of ``ssp`` (made on first use; all closed at exit)."""
    key = str(Path(ssp).resolve())
    with _LOCK:
        system = _SYSTEMS.get(key)
        if system is None:
            if not _SYSTEMS:
                atexit.register(close_warm_systems)
            system = _SYSTEMS[key] = WarmSystem(key)
        return system


def close_warm_systems() -> None:
    with _LOCK:
        systems = list(_SYSTEMS.values())
        _SYSTEMS.clear()
    for system in systems:
        system.close()
