"""Master algorithms: Jacobi, Gauss-Seidel and iterative coupling over a built ``System``.

A coupling algorithm is an object behind one interface (``CouplingAlgorithm``,
after libcosim's ``algorithm``): the order it steps the components in, what it
refuses before the start, and how it takes the macro steps. The command line
and ``cosimulate`` choose one by name (``coupling``). All three run inside one
step loop (``run_steps``), so real-time pacing, recording and the statistics
plug in at one place. Per macro step and component the exchange does at most
one batched input write, one doStep and one batched output read; inputs are
held (zero-order hold) over a component's step.

Multirate: a component with multiple k steps at every k-th macro step with
k*h; its inputs are held over that window and its outputs are published to the
others when the macro time reaches the end of its step.
"""
from __future__ import annotations

import math
import time
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Callable, Protocol

import numpy as np

from ..errors import UserError
from ..limits import check, limit
from . import native_loop
from .component import Component, ComponentError
from .interrupts import deferred_interrupt
from .system import CosimulationError, System


class Pacer(Protocol):
    """Keeps the loop in step with something else (e.g. the wall clock for --realtime)."""

    def start(self, start_time: float) -> None: ...

    def wait_until(self, simulated_time: float) -> None: ...


class StepObserver(Protocol):
    def record(self, row: int, time: float, y: np.ndarray) -> None: ...


@dataclass
class Timing:
    """Wall time one component spent in doStep, get and set, and how many calls."""

    doStep_s: float = 0.0
    get_s: float = 0.0
    set_s: float = 0.0
    calls: int = 0

    def as_dict(self) -> dict:
        return {"doStep_s": self.doStep_s, "get_s": self.get_s, "set_s": self.set_s, "calls": self.calls}


@dataclass
class LoopStatistics:
    """What a step loop did: steps, wall time, per-component timing, iterations."""

    steps: int = 0
    wall_time_s: float = 0.0
    timing: dict[str, Timing] = field(default_factory=dict)
    iterations_total: int = 0
    iterations_max: int = 0
    init_iterations: int = 0
    loop: str = "python"  # which step loop ran: "python" or "native" (compiled, see native_loop)


@dataclass(slots=True, eq=False)
class PlanEntry:
    """One component's part of every macro step, resolved before the clock starts."""

    name: str
    component: Component
    do_step: Callable[[float, float], None]
    reader: Callable[[], np.ndarray] | None  # the batched read of its outputs in y
    writer: Callable[[np.ndarray], None] | None  # the batched write of its inputs
    index: np.ndarray  # inputs = factor * y[index] + offset
    factor: np.ndarray
    offset: np.ndarray
    out: slice  # where its outputs lie in y
    multiple: int  # it steps every multiple-th macro step, with multiple * step
    timing: Timing
    buffer: np.ndarray | None  # its inputs are computed into this (the writer's own, when it has one)
    plain: bool  # factor 1 and offset 0 throughout: the scaling is skipped


# -- ordering -------------------------------------------------------------------

def _has_feedthrough(system: System, name: str) -> bool:
    """Does any output of ``name`` that the system reads depend directly on an input? (undeclared: yes)"""
    deps = system.components[name].capabilities.output_dependencies
    for output in system.outputs[name]:
        declared = deps.get(output)
        if declared is None or declared:
            return True
    return False


def gauss_seidel_order(system: System) -> list[str]:
    """Components in signal-flow order; cycles are broken at a component without feedthrough first.

    Edges go from a component to the ones that read its outputs. Among the
    components that remain in a cycle, the next one taken is the first (in
    SSD order) without direct feedthrough, else the first in SSD order, so
    the order never depends on anything but the system description.
    """
    names = list(system.components)
    readers_of = {n: set() for n in names}
    for name, coupling in system.couplings.items():
        for source in coupling.sources:
            element = source.partition(".")[0] if "." in source else ""
            if element in readers_of and element != name:
                readers_of[element].add(name)
    incoming = {n: sum(n in readers_of[m] for m in names) for n in names}
    order, remaining = [], list(names)
    while remaining:
        ready = [n for n in remaining if incoming[n] == 0]
        if not ready:
            free_of_feedthrough = [n for n in remaining if not _has_feedthrough(system, n)]
            ready = [(free_of_feedthrough or remaining)[0]]
        else:
            ready = ready[:1]
        for n in ready:
            order.append(n)
            remaining.remove(n)
            for m in readers_of[n]:
                incoming[m] -= 1
    return order


# -- checks before the run ---------------------------------------------------------

def plan_steps(system: System, step: float, start: float, stop: float, multiples: dict[str, int],
               algorithm: "CouplingAlgorithm") -> int:
    """The number of macro steps; refuses (UserError, one line) what the components cannot do."""
    if not step > 0:
        raise UserError(f"the communication step must be positive (got {step})")
    if not stop > start:
        raise UserError(f"the stop time {stop} must be after the start time {start}")
    exact = (stop - start) / step
    if not exact <= limit("steps"):  # before anything is sized by it; infinity too
        check("steps", exact if math.isinf(exact) else math.ceil(exact), f"--stop {stop:g} at --step {step:g}")
    steps = round(exact)
    if steps < 1 or abs(exact - steps) > 1e-9 * max(1.0, exact):
        raise UserError(f"the stop time {stop:g} is not a whole number of steps of {step:g} "
                        f"({exact:.6g} steps); every FMU is stepped with a constant step")
    for name, k in multiples.items():
        if name not in system.components:
            raise UserError(f"--multiple {name}={k}: no component {name!r}")
        if int(k) != k or k < 1:
            raise UserError(f"--multiple {name}={k}: the multiple must be a positive whole number")
        if steps % k:
            raise UserError(f"--multiple {name}={k} does not fit the run: {steps} steps of {step:g} "
                            f"are not a multiple of {k}")
    algorithm.check(system, multiples)
    for name, component in system.components.items():
        h = step * multiples.get(name, 1)
        fixed = component.capabilities.fixed_step
        if fixed:
            ratio = h / fixed
            if abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio) or round(ratio) < 1:
                raise UserError(f"component {name!r} accepts only whole multiples of its step {fixed:g}; "
                                f"a communication step of {h:g} is not one")
    return steps


# -- the coupling algorithms -----------------------------------------------------------

@dataclass
class Run:
    """What a coupling algorithm steps: the plan, the clock and who watches."""

    system: System
    plan: list[PlanEntry]
    step: float
    start: float
    steps: int
    observer: StepObserver | None
    pacer: Pacer | None
    stats: LoopStatistics
    at: list[int]  # the macro step being taken (after a failure: the one that failed)
    interrupt: object = None  # the deferred Ctrl-C, checked between steps
    native: object = None  # the compiled loop's structs, when it runs this system


class CouplingAlgorithm(ABC):
    """How the components of a system are coupled over one macro step. An algorithm keeps no
    state of a run (that is in ``Run``), so one object may serve any number of runs."""

    name: str
    needs_state: bool = False  # rolls components back through get/set state

    def order(self, system: System) -> list[str]:
        """The order the components are stepped in (by default the signal flow's)."""
        return gauss_seidel_order(system)

    def check(self, system: System, multiples: dict[str, int]) -> None:
        """Refuse (UserError, one line) what this algorithm cannot do with these components."""

    def prepare(self, run: Run) -> None:
        """Set up what the steps need, before the clock starts."""

    @abstractmethod
    def advance(self, run: Run) -> None:
        """Take ``run.steps`` macro steps (the observer saw row 0 already)."""

    def summary(self, stats: LoopStatistics) -> dict:
        """Entries of this algorithm for summary.json."""
        return {}


class _Exchange(CouplingAlgorithm):
    """Write, step, read per component; in compiled code when every component allows it."""

    jacobi = False

    def prepare(self, run: Run) -> None:
        # The compiled loop's structs are its plan, made before the clock starts like the plan.
        if _native_possible(run.plan, run.observer):
            run.native = native_loop.NativeLoop(run.system, run.plan, self.jacobi, run.step, run.start, run.observer)

    def advance(self, run: Run) -> None:
        if run.native is not None:
            run.stats.loop = "native"
            _native_exchange_loop(run.native, run.step, run.start, run.steps, run.pacer, run.at, run.interrupt,
                                  getattr(run.observer, "capacity", native_loop.CHUNK))
        else:
            _exchange_loop(run.plan, run.system.y, self.jacobi, run.step, run.start, run.steps, run.observer,
                           run.pacer, run.at, run.interrupt)


class GaussSeidel(_Exchange):
    """Each component steps on the outputs of those before it in this macro step (signal-flow order)."""

    name = "gauss-seidel"


class Jacobi(_Exchange):
    """Every component steps on the outputs of the previous exchange, in the SSD's order."""

    name = "jacobi"
    jacobi = True

    def order(self, system: System) -> list[str]:
        return list(system.components)


class Iterative(CouplingAlgorithm):
    """Fixed-point coupling: every macro step is rolled back and repeated until the outputs agree."""

    name = "iterative"
    needs_state = True

    def __init__(self, tolerance: float = 1e-10, max_iterations: int = 20):
        self.tolerance, self.max_iterations = tolerance, max_iterations

    def check(self, system: System, multiples: dict[str, int]) -> None:
        if any(k != 1 for k in multiples.values()):
            raise UserError("iterative coupling does not support multirate (--multiple) steps")
        cannot = [n for n, c in system.components.items() if not c.capabilities.can_get_and_set_state]
        if cannot:
            raise UserError("iterative coupling needs to roll back every component, but "
                            + ", ".join(repr(n) for n in cannot)
                            + " cannot get/set its state (canGetAndSetFMUstate is false)")

    def advance(self, run: Run) -> None:
        for n in range(run.steps):
            run.at[0] = n
            run.interrupt.check()
            _iterate(run, run.start + n * run.step, self.tolerance, self.max_iterations)
            if run.observer is not None:
                run.observer.record(n + 1, run.start + (n + 1) * run.step, run.system.y)
            if run.pacer is not None:
                run.pacer.wait_until(run.start + (n + 1) * run.step)

    def summary(self, stats: LoopStatistics) -> dict:
        return {"iterations_total": stats.iterations_total, "iterations_max": stats.iterations_max}


ALGORITHMS = {algorithm.name: algorithm for algorithm in (Jacobi, GaussSeidel, Iterative)}


def coupling(name: str, **options) -> CouplingAlgorithm:
    """The coupling algorithm called ``name``; ``options`` (tolerance, max_iterations) go to the
    iterative one, the others take none."""
    if name not in ALGORITHMS:
        raise UserError(f"unknown algorithm {name!r} (choose from {', '.join(ALGORITHMS)})")
    kind = ALGORITHMS[name]
    return kind(**options) if kind is Iterative else kind()


# -- the step loop -------------------------------------------------------------------

def make_plan(system: System, order: list[str], stats: LoopStatistics, multiples: dict[str, int]) -> list[PlanEntry]:
    """Every component's PlanEntry, in ``order``."""
    plan = []
    for name in order:
        component = system.components[name]
        coupling_ = system.couplings[name]
        writer = system.writers.get(name)
        # Inputs are computed into the writer's own buffer when it has one; the
        # scaling is skipped for plain connections (no unit change, no transformation).
        buffer = getattr(writer, "buffer", None)
        if buffer is None and writer is not None:
            buffer = np.zeros(len(coupling_.index))
        plan.append(PlanEntry(
            name=name, component=component, do_step=component.do_step, reader=system.readers.get(name),
            writer=writer, index=coupling_.index, factor=coupling_.factor, offset=coupling_.offset,
            out=system.output_slices[name], multiple=int(multiples.get(name, 1)),
            timing=stats.timing.setdefault(name, Timing()), buffer=buffer,
            plain=bool(np.all(coupling_.factor == 1.0) and np.all(coupling_.offset == 0.0))))
    return plan


def run_steps(system: System, *, algorithm: CouplingAlgorithm, step: float, start: float, steps: int,
              multiples: dict[str, int], observer: StepObserver | None = None, pacer: Pacer | None = None,
              stats: LoopStatistics | None = None, on_hang=None, hang_grace: float = 3.0,
              last_words=None) -> LoopStatistics:
    """Step an initialized system ``steps`` times; the observer sees row 0 (start) and every step.

    ``on_hang(request)`` is what the interrupt watchdog calls before it ends the
    process when a stop request is not taken within ``hang_grace`` seconds;
    the compiled loop's watchdog writes ``last_words`` (interrupts.LastWords) instead."""
    stats = stats or LoopStatistics()
    perf = time.perf_counter
    run = Run(system, make_plan(system, algorithm.order(system), stats, multiples), step, start, steps,
              observer, pacer, stats, at=[0])
    algorithm.prepare(run)
    if observer is not None:
        observer.record(0, start, system.y)
    if pacer is not None:
        pacer.start(start)
    wall_start = perf()
    try:
        native = native_loop.load() if run.native is not None else None
        with deferred_interrupt(hang_grace, on_hang, native, last_words) as interrupt:
            run.interrupt = interrupt
            algorithm.advance(run)
        run.at[0] = steps
    except ComponentError as exc:
        raise CosimulationError(str(exc)) from None
    finally:
        stats.steps = run.at[0]
        stats.wall_time_s += perf() - wall_start
    return stats


def _native_possible(plan: list[PlanEntry], observer) -> bool:
    """Can the compiled loop run this system (see native_loop)?"""
    if not native_loop.enabled() or native_loop.load() is None:
        return False
    if observer is not None and not hasattr(observer, "native_rows"):
        return False
    return all(entry.component.native_calls() is not None for entry in plan)


def _native_exchange_loop(loop, step, start, steps, pacer, at, interrupt, rows: int) -> None:
    """``_exchange_loop`` in compiled code: in chunks (at most ``rows``, what the recorder holds at once),
    or one step at a time when paced."""
    chunk = 1 if pacer is not None else min(native_loop.CHUNK, rows)
    try:
        n = 0
        while n < steps:
            at[0] = n
            interrupt.check()
            count = min(chunk, steps - n)
            try:
                n += loop.run(n, count)
            except ComponentError:
                at[0] = n + loop.completed
                raise
            if pacer is not None:
                pacer.wait_until(start + n * step)
    finally:
        loop.flush_timing()


def _exchange_loop(plan, y, jacobi, step, start, steps, observer, pacer, at, interrupt) -> None:
    """Jacobi and Gauss-Seidel: write, step, read per component, the exchange written out inline.

    This is the hot path of every run, so each component costs three C calls,
    a ``take`` and four clock readings per step (the clock readings between
    write, doStep and read are shared); timings are summed in locals and
    added to the statistics once, also when a component fails.
    """
    perf = time.perf_counter
    multiply, add = np.multiply, np.add
    entries = [(e.component.do_step, e.reader, e.writer, e.index, e.factor, e.offset, e.out, e.multiple, e.buffer,
                e.plain, step * e.multiple) for e in plan]
    count = len(entries)
    set_s, do_s, get_s, calls = [0.0] * count, [0.0] * count, [0.0] * count, [0] * count
    multirate = any(entry[7] != 1 for entry in entries)
    stepped = [True] * count  # which components step (and publish) in this macro step
    published = [True] * count
    try:
        for n in range(steps):
            at[0] = n
            interrupt.check()
            t = start + n * step
            if multirate:
                for i, entry in enumerate(entries):
                    stepped[i] = n % entry[7] == 0
                    published[i] = (n + 1) % entry[7] == 0
            i = 0
            for do_step, reader, writer, index, factor, offset, out, k, buffer, plain, h in entries:
                if stepped[i]:
                    t0 = perf()
                    if writer is not None:
                        y.take(index, out=buffer, mode="clip")  # indices are valid; "clip" avoids a copy
                        if not plain:
                            multiply(buffer, factor, out=buffer)
                            add(buffer, offset, out=buffer)
                        writer(buffer)
                    t1 = perf()
                    do_step(t, h)
                    t2 = perf()
                    set_s[i] += t1 - t0
                    do_s[i] += t2 - t1
                    calls[i] += 1
                    if not jacobi and published[i] and reader is not None:
                        y[out] = reader()
                        get_s[i] += perf() - t2
                elif not jacobi and published[i] and reader is not None:
                    t2 = perf()
                    y[out] = reader()
                    get_s[i] += perf() - t2
                i += 1
            if jacobi:
                # every component stepped on the values of the previous exchange; publish now
                i = 0
                for entry in entries:
                    reader = entry[1]
                    if published[i] and reader is not None:
                        t2 = perf()
                        y[entry[6]] = reader()
                        get_s[i] += perf() - t2
                    i += 1
            if observer is not None:
                observer.record(n + 1, start + (n + 1) * step, y)
            if pacer is not None:
                pacer.wait_until(start + (n + 1) * step)
    finally:
        for i, timing in enumerate(entry.timing for entry in plan):
            timing.set_s += set_s[i]
            timing.doStep_s += do_s[i]
            timing.get_s += get_s[i]
            timing.calls += calls[i]


def _iterate(run: Run, t: float, tolerance: float, max_iterations: int) -> None:
    """One macro step of fixed-point coupling: roll back and redo until the coupled outputs agree."""
    plan, y, stats, step = run.plan, run.system.y, run.stats, run.step
    perf = time.perf_counter
    states = [entry.component.get_state() for entry in plan]
    guess = y.copy()
    try:
        for iteration in range(1, max_iterations + 1):
            if iteration > 1:
                for entry, state in zip(plan, states):
                    entry.component.set_state(state)
            for entry in plan:
                if entry.writer is not None:  # the inputs from the guess
                    t0 = perf()
                    buffer = entry.buffer
                    guess.take(entry.index, out=buffer, mode="clip")  # indices are valid; "clip" avoids a copy
                    if not entry.plain:
                        np.multiply(buffer, entry.factor, out=buffer)
                        np.add(buffer, entry.offset, out=buffer)
                    entry.writer(buffer)
                    entry.timing.set_s += perf() - t0
                t0 = perf()
                entry.do_step(t, step * entry.multiple)
                entry.timing.doStep_s += perf() - t0
                entry.timing.calls += 1
            for entry in plan:
                if entry.reader is not None:
                    t0 = perf()
                    y[entry.out] = entry.reader()
                    entry.timing.get_s += perf() - t0
            change = np.abs(y - guess)
            if not change.size or np.all(change <= tolerance * (1.0 + np.abs(y))):
                break
            guess[:] = y
        else:
            worst = int(np.argmax(change))
            raise CosimulationError(f"iterative coupling did not converge at t={t:g} in {max_iterations} "
                                    f"iterations (largest change {change[worst]:.3g} at "
                                    f"{run.system.output_names[worst]})")
    finally:
        for entry, state in zip(plan, states):
            entry.component.free_state(state)
    stats.iterations_total += iteration
    stats.iterations_max = max(stats.iterations_max, iteration)
