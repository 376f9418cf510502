"""Master algorithms: Jacobi, Gauss-Seidel and iterative coupling over a built ``System``.

All three share one step loop (``run_steps``), so real-time pacing and
recording plug in at one place. Per macro step and component the loop does at
most one batched input write, one doStep and one batched output read; inputs
are held (zero-order hold) over a component's step.

Multirate: a component with multiple k steps at every k-th macro step with
k*h; its inputs are held over that window and its outputs are published to the
others when the macro time reaches the end of its step.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from ..errors import UserError
from ..limits import check, limit
from . import native_loop
from .component import ComponentError
from .interrupts import deferred_interrupt
from .system import CosimulationError, System

ALGORITHMS = ("jacobi", "gauss-seidel", "iterative")


class Pacer(Protocol):
    """Keeps the loop in step with something else (e.g. the wall clock for --realtime)."""

    def start(self, start_time: float) -> None: ...

    def wait_until(self, simulated_time: float) -> None: ...


class StepObserver(Protocol):
    def record(self, row: int, time: float, y: np.ndarray) -> None: ...


@dataclass
class Timing:
    doStep_s: float = 0.0
    get_s: float = 0.0
    set_s: float = 0.0
    calls: int = 0

    def as_dict(self) -> dict:
        return {"doStep_s": self.doStep_s, "get_s": self.get_s, "set_s": self.set_s, "calls": self.calls}


@dataclass
class LoopStatistics:
    steps: int = 0
    wall_time_s: float = 0.0
    timing: dict[str, Timing] = field(default_factory=dict)
    iterations_total: int = 0
    iterations_max: int = 0
    init_iterations: int = 0
    loop: str = "python"  # which step loop ran: "python" or "native" (compiled, see native_loop)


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
               algorithm: str) -> int:
    """The number of macro steps; refuses (UserError, one line) what the components cannot do."""
    if algorithm not in ALGORITHMS:
        raise UserError(f"unknown algorithm {algorithm!r} (choose from {', '.join(ALGORITHMS)})")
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
    if algorithm == "iterative":
        if any(k != 1 for k in multiples.values()):
            raise UserError("iterative coupling does not support multirate (--multiple) steps")
        cannot = [n for n, c in system.components.items() if not c.capabilities.can_get_and_set_state]
        if cannot:
            raise UserError("iterative coupling needs to roll back every component, but "
                            + ", ".join(repr(n) for n in cannot)
                            + " cannot get/set its state (canGetAndSetFMUstate is false)")
    for name, component in system.components.items():
        h = step * multiples.get(name, 1)
        fixed = component.capabilities.fixed_step
        if fixed:
            ratio = h / fixed
            if abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio) or round(ratio) < 1:
                raise UserError(f"component {name!r} accepts only whole multiples of its step {fixed:g}; "
                                f"a communication step of {h:g} is not one")
    return steps


# -- the step loop -------------------------------------------------------------------

def run_steps(system: System, *, algorithm: str, step: float, start: float, steps: int,
              multiples: dict[str, int], observer: StepObserver | None = None, pacer: Pacer | None = None,
              order: list[str] | None = None, tolerance: float = 1e-10, max_iterations: int = 20,
              stats: LoopStatistics | None = None) -> LoopStatistics:
    """Step an initialized system ``steps`` times; the observer sees row 0 (start) and every step."""
    stats = stats or LoopStatistics()
    order = order or (gauss_seidel_order(system) if algorithm == "gauss-seidel" else list(system.components))
    perf = time.perf_counter
    y = system.y
    plan = []
    for name in order:
        component = system.components[name]
        coupling = system.couplings[name]
        timing = stats.timing.setdefault(name, Timing())
        k = int(multiples.get(name, 1))
        writer = system.writers.get(name)
        # Inputs are computed into the writer's own buffer when it has one; the
        # scaling is skipped for plain connections (no unit change, no transformation).
        buffer = getattr(writer, "buffer", None)
        if buffer is None and writer is not None:
            buffer = np.zeros(len(coupling.index))
        plain = bool(np.all(coupling.factor == 1.0) and np.all(coupling.offset == 0.0))
        plan.append((name, component, component.do_step, system.readers.get(name), writer,
                     coupling.index, coupling.factor, coupling.offset, system.output_slices[name], k, timing,
                     buffer, plain))
    # The compiled loop's structs are its plan, made before the clock starts like the one above.
    native = (native_loop.NativeLoop(system, plan, algorithm == "jacobi", step, start, observer)
              if algorithm != "iterative" and _native_possible(plan, observer) else None)
    if observer is not None:
        observer.record(0, start, y)
    if pacer is not None:
        pacer.start(start)

    multiply, add = np.multiply, np.add

    def write(entry, source):
        writer = entry[4]
        if writer is not None:
            t0 = perf()
            buffer = entry[11]
            source.take(entry[5], out=buffer, mode="clip")  # indices are valid; "clip" avoids a copy
            if not entry[12]:
                multiply(buffer, entry[6], out=buffer)
                add(buffer, entry[7], out=buffer)
            writer(buffer)
            entry[10].set_s += perf() - t0

    def read(entry):
        reader = entry[3]
        if reader is not None:
            t0 = perf()
            y[entry[8]] = reader()
            entry[10].get_s += perf() - t0

    def advance(entry, t, n):
        t0 = perf()
        entry[2](t, step * entry[9])
        timing = entry[10]
        timing.doStep_s += perf() - t0
        timing.calls += 1

    wall_start = perf()
    at = [0]  # the macro step being taken (after a failure: the one that failed)
    try:
        with deferred_interrupt() as interrupt:
            if algorithm == "iterative":
                for n in range(steps):
                    at[0] = n
                    interrupt.check()
                    t = start + n * step
                    _iterate(plan, system, y, t, step, tolerance, max_iterations, stats, write, read, advance, n)
                    if observer is not None:
                        observer.record(n + 1, start + (n + 1) * step, y)
                    if pacer is not None:
                        pacer.wait_until(start + (n + 1) * step)
            elif native is not None:
                stats.loop = "native"
                _native_exchange_loop(native, step, start, steps, pacer, at, interrupt)
            else:
                _exchange_loop(plan, y, algorithm == "jacobi", step, start, steps, observer, pacer, at, interrupt)
        at[0] = steps
    except ComponentError as exc:
        raise CosimulationError(str(exc)) from None
    finally:
        stats.steps = at[0]
        stats.wall_time_s += perf() - wall_start
    return stats


def _native_possible(plan, observer) -> bool:
    """Can the compiled loop run this system (see native_loop)?"""
    if not native_loop.enabled() or native_loop.load() is None:
        return False
    if observer is not None and not hasattr(observer, "native_target"):
        return False
    return all(entry[1].native_calls() is not None for entry in plan)


def _native_exchange_loop(loop, step, start, steps, pacer, at, interrupt) -> None:
    """``_exchange_loop`` in compiled code: in chunks, or one step at a time when paced."""
    chunk = 1 if pacer is not None else native_loop.CHUNK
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
    entries = [(component.do_step, reader, writer, index, factor, offset, out, k, buffer, plain, step * k)
               for (_, component, _, reader, writer, index, factor, offset, out, k, _, buffer, plain) in plan]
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
        for i, (_, _, _, _, _, _, _, _, _, _, timing, _, _) in enumerate(plan):
            timing.set_s += set_s[i]
            timing.doStep_s += do_s[i]
            timing.get_s += get_s[i]
            timing.calls += calls[i]


def _iterate(plan, system, y, t, step, tolerance, max_iterations, stats, write, read, advance, n):
    """One macro step of fixed-point coupling: roll back and redo until the coupled outputs agree."""
    states = [entry[1].get_state() for entry in plan]
    guess = y.copy()
    try:
        for iteration in range(1, max_iterations + 1):
            if iteration > 1:
                for entry, state in zip(plan, states):
                    entry[1].set_state(state)
            for entry in plan:
                write(entry, guess)
                advance(entry, t, n)
            for entry in plan:
                read(entry)
            change = np.abs(y - guess)
            if not change.size or np.all(change <= tolerance * (1.0 + np.abs(y))):
                break
            guess[:] = y
        else:
            worst = int(np.argmax(change))
            raise CosimulationError(f"iterative coupling did not converge at t={t:g} in {max_iterations} "
                                    f"iterations (largest change {change[worst]:.3g} at "
                                    f"{system.output_names[worst]})")
    finally:
        for entry, state in zip(plan, states):
            entry[1].free_state(state)
    stats.iterations_total += iteration
    stats.iterations_max = max(stats.iterations_max, iteration)


def observed_order(steps: list[float], errors: list[float]) -> float:
    """The slope of log(error) over log(step): the convergence order a set of runs shows."""
    slope, _ = np.polyfit(np.log(steps), np.log(errors), 1)
    return float(slope)

