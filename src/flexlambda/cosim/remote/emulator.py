"""A hardware stand-in: a plant that runs against the wall clock.

``HilEmulator`` is a Component, served like any other over the remote
protocol, but it behaves as a real machine behind a real-time target does:

- After ``exit_initialization_mode`` a thread advances the plant every
  ``period`` of wall time, whether or not the master keeps up. When the
  thread falls behind (a slow step, the machine busy) it catches up with
  back-to-back steps, so plant time stays tied to wall time; the largest lag
  is reported when the run ends.
- ``set_real`` on an input takes effect from the next internal step on; the
  plant always applies the last inputs it received (held, as a drive holds its
  last command). With ``latency`` = L cycles the inputs sent with
  ``do_step(t, h)`` act from the cycle L cycles after t instead, whenever within
  those L cycles they arrive (a target that applies commands at a fixed latency,
  which a controller can compute ahead for); inputs sent without a step act
  after L + 1 cycles at the latest (a safe command must arrive).
- ``get_real`` reports the measurement the plant latched at the cycle
  boundary the last ``do_step`` asked for (a real-time target samples its
  sensors at every cycle and keeps the samples), so a master that arrives
  late still gets the state at the time it asks about, and only its commands
  take effect late; before the first step, the initial state. ``hil_time``
  reports the time of the sample.
- ``do_step(t, h)`` does not compute anything: it waits until the plant has
  reached ``t + h`` and returns at once when the plant is already past it
  (the master was late). The master thus runs at the plant's pace. The
  first ``do_step`` starts the plant's real-time loop (until then it rests at
  its initial state, as a robot waits for its controller).

Safety, as a drive amplifier provides it: limits on inputs or outputs (say
|u| above a force limit, a cart beyond its rail) latch a fault, and so does a
watchdog when the master has been silent too long (the link dropped). From
then on the drive inputs are held at zero whatever is commanded (inputs sent
are still recorded and reported, so the master's safe command can be seen),
and every ``do_step`` raises ``HardwareFault`` with the reason; ``hil_fault``
reads 1. Every force that reaches the plant (the drive commands and the
spec's ``force_inputs``: friction, an external load) must have a limit, and a
fault holds all of them at zero; a non-finite input or plant state is a fault
too. A master that dies or loses the link stops calling, so the watchdog
puts the plant in that safe state within ``watchdog`` seconds.

The plant is anything with ``advance(h, inputs)`` and ``outputs()``, built
by ``PlantSpec.build`` from the parameters the master set in initialization
mode; the robot is one such plant (``hil_command``), a point mass another
(``MassPlant``, for tests).
"""
from __future__ import annotations

import collections
import math
import threading
import time
from dataclasses import dataclass
from typing import Any, Callable, Mapping, Protocol, Sequence, TextIO

from ..master.component import Capabilities, Component, ComponentError, Variable
from .server import HardwareFault

EXTRA_OUTPUTS = {"hil_time": "s", "hil_fault": None}
MAX_AHEAD = 10.0  # s of plant time a do_step may wait for
MAX_LATENCY = 16  # cycles: a fixed command latency longer than this is a typo


class RealTimePlant(Protocol):
    def advance(self, h: float, inputs: Mapping[str, float]) -> None: ...

    def outputs(self) -> Mapping[str, float]: ...


@dataclass
class PlantSpec:
    """The connectors of a plant and how to build it from its parameters."""

    inputs: dict[str, str | None]  # name -> unit
    outputs: dict[str, str | None]
    parameters: dict[str, tuple[Any, str | None]]  # name -> (default, unit); the type follows the default
    build: Callable[[dict[str, Any]], RealTimePlant]
    drive_inputs: tuple[str, ...] = ()  # zeroed on a fault
    # every other input that is a force on the mechanism (friction, an external load): each one
    # must have a limit, and a fault zeroes them too, so nothing the master sends moves the plant
    force_inputs: tuple[str, ...] = ()

    @property
    def zeroed_on_fault(self) -> tuple[str, ...]:
        return tuple(dict.fromkeys((*self.drive_inputs, *self.force_inputs)))


def _type_of(value: Any) -> str:
    if isinstance(value, bool):
        return "Boolean"
    if isinstance(value, int):
        return "Integer"
    if isinstance(value, str):
        return "String"
    return "Real"


@dataclass(frozen=True)
class Limit:
    name: str
    low: float
    high: float

    def violated(self, value: float) -> bool:
        return not (self.low <= value <= self.high)  # NaN violates too


class HilEmulator(Component):
    def __init__(self, spec: PlantSpec, *, name: str = "hil", period: float = 1e-3,
                 limits: Sequence[Limit] = (), watchdog: float | None = 1.0, latency: int = 0,
                 clock: Callable[[], float] = time.perf_counter, log: TextIO | None = None):
        if not period > 0:
            raise ValueError("the internal step must be positive")
        if not (isinstance(latency, int) and 0 <= latency <= MAX_LATENCY):
            raise ValueError(f"the latency must be a whole number of cycles in [0, {MAX_LATENCY}]")
        self.latency = latency
        self.name = name
        self.spec = spec
        self.period = period
        self.watchdog = watchdog
        self._clock = clock
        self._log = log
        self.variables: dict[str, Variable] = {}
        vr = 0
        for causality, names in (("input", spec.inputs), ("output", {**spec.outputs, **EXTRA_OUTPUTS})):
            for var_name, unit in names.items():
                type_ = "Integer" if var_name == "hil_fault" else "Real"
                start = 0 if type_ == "Integer" else 0.0
                self.variables[var_name] = Variable(var_name, vr, type_, causality, "continuous"
                                                    if type_ == "Real" else "discrete", unit,
                                                    start if causality == "input" else None)
                vr += 1
        for var_name, (default, unit) in spec.parameters.items():
            self.variables[var_name] = Variable(var_name, vr, _type_of(default), "parameter", "fixed",
                                                unit, default)
            vr += 1
        self._by_vr = {v.value_reference: v for v in self.variables.values()}
        known = set(spec.inputs) | set(spec.outputs)
        for limit in limits:
            if limit.name not in known:
                raise ValueError(f"a limit names '{limit.name}', which is not an input or output of the plant")
        unlimited = [n for n in spec.zeroed_on_fault if n not in {limit.name for limit in limits}]
        if unlimited:
            raise ValueError(f"no limit on {', '.join(unlimited)}: every force that reaches the plant needs one "
                             "(--limit NAME:LOW:HIGH)")
        self.limits = tuple(limits)
        # 'no feedthrough': the outputs are the plant's state, the inputs act from the next step on
        self.capabilities = Capabilities(can_get_and_set_state=False, can_serialize_state=False,
                                         can_handle_variable_step=True, fmi_version="2.0",
                                         output_dependencies={n: [] for n in spec.outputs})
        self._inputs = {n: 0.0 for n in spec.inputs}
        # with a latency: inputs received since the last step, and those due at a cycle (its index)
        self._pending: dict[str, float] = {}
        self._pending_since = 0.0
        self._due: dict[int, dict[str, float]] = {}
        self._parameters = {n: default for n, (default, _) in spec.parameters.items()}
        self._outputs: dict[str, float] = {n: 0.0 for n in spec.outputs}
        self._lock = threading.Condition()
        self._thread: threading.Thread | None = None
        self._running = False
        self._plant: RealTimePlant | None = None
        self._t0 = 0.0
        self._time = 0.0
        self.fault: str | None = None
        # (time, outputs) of the last cycles, and the sample the last do_step latched
        self._history: collections.deque = collections.deque(maxlen=256)
        self._latched: tuple[float, dict[str, float]] | None = None
        self.max_lag = 0.0
        self.late_steps = 0
        self._last_call = clock()

    # -- the real-time loop -----------------------------------------------------
    def _run(self) -> None:
        dt = self.period
        clock = self._clock
        wall0 = clock()
        steps = 0
        while self._running:
            deadline = wall0 + (steps + 1) * dt
            now = clock()
            if now < deadline:
                if deadline - now > 2e-4:
                    time.sleep(deadline - now - 2e-4)
                while clock() < deadline:
                    pass
            else:
                lag = now - deadline
                if lag > dt:
                    self.late_steps += 1
                self.max_lag = max(self.max_lag, lag)
            t = self._t0 + (steps + 1) * dt
            with self._lock:
                if self.latency:
                    self._apply_due(steps)
                inputs = dict(self._inputs)
                # checked before they act: a force beyond its limit never reaches the plant
                fault = self._check_inputs(inputs, t) if self.fault is None else None
                if self.fault is not None or fault is not None:
                    inputs.update((n, 0.0) for n in self.spec.zeroed_on_fault)
            try:
                self._plant.advance(dt, inputs)
                outputs = dict(self._plant.outputs())
                fault = fault or self._check_outputs(outputs, t)
            except Exception as exc:  # the plant itself failed: as a fault, the thread stops
                outputs, fault = self._outputs, f"the plant failed: {exc}"
                self._running = False
            steps += 1
            with self._lock:
                self._outputs = outputs
                self._time = self._t0 + steps * dt
                self._history.append((self._time, outputs))
                if fault is not None and self.fault is None:
                    self.fault = fault
                    self._say(f"FAULT at t = {self._time:.4f} s: {fault}; held at zero: "
                              f"{', '.join(self.spec.zeroed_on_fault) or 'nothing'}")
                self._lock.notify_all()

    def _apply_due(self, step: int) -> None:
        """With a latency: the inputs due at cycle ``step`` (or before) take effect, and so do inputs
        sent without a step once they have waited latency + 1 cycles (under the lock)."""
        for index in sorted(k for k in self._due if k <= step):
            self._inputs.update(self._due.pop(index))
        if self._pending and self._time - self._pending_since >= (self.latency + 1) * self.period - 1e-12:
            self._inputs.update(self._pending)
            self._pending = {}

    def _check_inputs(self, inputs: Mapping[str, float], t: float) -> str | None:
        for limit in self.limits:
            if limit.name in inputs and limit.violated(inputs[limit.name]):
                return self._beyond(limit, inputs[limit.name], t)
        for name, value in inputs.items():
            if not math.isfinite(value):
                return f"the input {name} is {value} at t = {t:.4f} s"
        if self.watchdog is not None and self._clock() - self._last_call > self.watchdog:
            return f"watchdog: no call from the master for more than {self.watchdog:g} s"
        return None

    def _check_outputs(self, outputs: Mapping[str, float], t: float) -> str | None:
        for limit in self.limits:
            if limit.name in outputs and limit.violated(outputs[limit.name]):
                return self._beyond(limit, outputs[limit.name], t)
        for name, value in outputs.items():
            if not math.isfinite(value):
                return f"the plant output {name} is {value} at t = {t:.4f} s"
        return None

    @staticmethod
    def _beyond(limit: Limit, value: float, t: float) -> str:
        return f"drive limit: {limit.name} = {value:.6g} outside [{limit.low:g}, {limit.high:g}] at t = {t:.4f} s"

    def _touch(self) -> None:
        self._last_call = self._clock()

    def _say(self, text: str) -> None:
        if self._log is not None:
            print(f"flexlambda hil-emulator: {text}", file=self._log, flush=True)

    # -- life cycle -------------------------------------------------------------
    def instantiate(self) -> None:
        self._touch()

    def setup_experiment(self, start_time: float, stop_time: float | None = None,
                         tolerance: float | None = None) -> None:
        self._touch()
        self._t0 = self._time = float(start_time)

    def enter_initialization_mode(self) -> None:
        self._touch()

    def exit_initialization_mode(self) -> None:
        self._touch()
        try:
            self._plant = self.spec.build(dict(self._parameters))
            self._outputs = dict(self._plant.outputs())
        except Exception as exc:
            raise ComponentError(f"{self.name}: cannot build the plant: {exc}") from None

    def _start(self) -> None:
        """Start the real-time loop: the master's first step is the start signal.

        Until then the robot rests at its initial state with the drives off, as a
        real one waits for its controller: the other components' set-up (loading
        FMUs, a feedforward) neither eats into the run nor trips the watchdog.
        """
        self._running = True
        self._thread = threading.Thread(target=self._run, name="hil-plant", daemon=True)
        self._thread.start()
        self._say(f"running in real time from t = {self._t0:g} s, plant step every {self.period * 1e3:g} ms")

    def do_step(self, current_time: float, step_size: float) -> None:
        self._touch()
        if self._thread is None and self._plant is not None and self.fault is None:
            self._start()
        if self.latency and self._pending:  # this step's commands: due latency cycles after t
            index = int(round((current_time - self._t0) / self.period)) + self.latency
            with self._lock:
                self._due.setdefault(index, {}).update(self._pending)
                self._pending = {}
        target = current_time + step_size - 1e-9 * max(1.0, abs(current_time))
        if target - self._time > MAX_AHEAD:  # the wait would hold the server (and the plant) hostage
            raise ComponentError(f"{self.name}: do_step to t = {current_time + step_size:g} s, but the plant is at "
                                 f"{self._time:g} s; a step may end at most {MAX_AHEAD:g} s ahead of it")
        with self._lock:
            while self.fault is None and self._running and self._time < target:
                self._lock.wait(0.1)
            if self.fault is not None:  # the measurements from now on are the present state
                self._latched = (self._time, self._outputs)
                raise HardwareFault(f"{self.name}: {self.fault}")
            if self._time < target:
                raise ComponentError(f"{self.name}: the plant is not running")
            self._latched = self._sample_at(target)
        self._touch()

    def _sample_at(self, t: float) -> tuple[float, dict[str, float]]:
        """The sample of the first cycle at or after t (the newest one if t has left the history)."""
        for time_, outputs in self._history:
            if time_ >= t:
                return time_, outputs
        return self._time, self._outputs

    def _stop(self) -> None:
        self._running = False
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
            self._say(f"stopped at t = {self._time:.4f} s; largest lag of the plant loop "
                      f"{self.max_lag * 1e3:.3f} ms, {self.late_steps} steps more than one step late")

    def terminate(self) -> None:
        self._stop()

    def free(self) -> None:
        self._stop()

    # -- values -------------------------------------------------------------------
    def _variable(self, vr: int) -> Variable:
        try:
            return self._by_vr[vr]
        except KeyError:
            raise ComponentError(f"{self.name}: no variable with value reference {vr}") from None

    def _get(self, vrs: Sequence[int]) -> list:
        self._touch()
        with self._lock:
            sample_time, outputs = self._latched if self._latched is not None else (self._time, self._outputs)
            values = []
            for vr in vrs:
                name = self._variable(vr).name
                if name in self._inputs:
                    values.append(self._inputs[name])
                elif name in outputs:
                    values.append(outputs[name])
                elif name == "hil_time":
                    values.append(sample_time)
                elif name == "hil_fault":
                    values.append(int(self.fault is not None))
                else:
                    values.append(self._parameters[name])
            return values

    def _set(self, vrs: Sequence[int], values: Sequence[Any]) -> None:
        self._touch()
        with self._lock:
            for vr, value in zip(vrs, values):
                variable = self._variable(vr)
                if variable.causality == "input" and self.latency:
                    if not self._pending:
                        self._pending_since = self._time
                    self._pending[variable.name] = float(value)
                elif variable.causality == "input":
                    self._inputs[variable.name] = float(value)
                elif variable.causality == "parameter" and self._thread is None:
                    self._parameters[variable.name] = value
                else:
                    raise ComponentError(f"{self.name}: {variable.name} cannot be set now")
            if self.fault is not None:
                commanded = ", ".join(f"{self._variable(vr).name}={v:g}" for vr, v in zip(vrs, values)
                                      if self._variable(vr).causality == "input")
                if commanded:
                    self._say(f"after the fault the master commands {commanded}")

    def get_real(self, vrs: Sequence[int]) -> list[float]:
        return [float(v) for v in self._get(vrs)]

    def set_real(self, vrs: Sequence[int], values: Sequence[float]) -> None:
        self._set(vrs, [float(v) for v in values])

    def get_integer(self, vrs: Sequence[int]) -> list[int]:
        return [int(v) for v in self._get(vrs)]

    def set_integer(self, vrs: Sequence[int], values: Sequence[int]) -> None:
        self._set(vrs, [int(v) for v in values])

    def get_boolean(self, vrs: Sequence[int]) -> list[bool]:
        return [bool(v) for v in self._get(vrs)]

    def set_boolean(self, vrs: Sequence[int], values: Sequence[bool]) -> None:
        self._set(vrs, [bool(v) for v in values])

    def get_string(self, vrs: Sequence[int]) -> list[str]:
        return [str(v) for v in self._get(vrs)]

    def set_string(self, vrs: Sequence[int], values: Sequence[str]) -> None:
        self._set(vrs, [str(v) for v in values])


class MassPlant:
    """A point mass on a rail driven by a force: the simplest plant, exact over a step."""

    def __init__(self, mass: float, x0: float = 0.0, v0: float = 0.0):
        if not mass > 0:
            raise ValueError("the mass must be positive")
        self.mass, self.x, self.v = mass, x0, v0

    def advance(self, h: float, inputs: Mapping[str, float]) -> None:
        a = (inputs["u"] + inputs.get("F_ext", 0.0)) / self.mass
        self.x += self.v * h + 0.5 * a * h * h
        self.v += a * h

    def outputs(self) -> dict[str, float]:
        return {"x": self.x, "v": self.v}


MASS_PLANT = PlantSpec(
    inputs={"u": "N", "F_ext": "N"},
    outputs={"x": "m", "v": "m/s"},
    parameters={"mass": (1.0, "kg"), "x0": (0.0, "m")},
    build=lambda p: MassPlant(float(p["mass"]), float(p["x0"])),
    drive_inputs=("u",),
    force_inputs=("F_ext",),
)
MASS_LIMITS = ("u:-1000:1000", "F_ext:-1000:1000")
