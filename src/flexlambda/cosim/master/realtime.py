"""Pacing a co-simulation to the wall clock.

The master calls ``pacer.start(t0)`` once the components are initialized and
``pacer.wait_until(t)`` when it has computed the communication point ``t``: the
pacer holds the loop until the wall clock reaches the deadline of ``t``
(``start wall time + (t - t0) / speed``). It sleeps most of the way and
busy-waits the last fraction of a millisecond, because ``time.sleep`` on a
general-purpose kernel wakes up tens of microseconds late.

The first step is the start-up: first calls cost more (caches, lazy set-up),
and a remote real-time component (the HIL emulator) starts its own clock at
its first step. When the first step overruns its deadline, the schedule is
moved back by the overrun instead of counting a miss, so the deadlines that
follow are those of the running loop, not of its start.

Lateness of a step is how far past its deadline the loop was released:
the arrival time when the master arrived late (a missed deadline), else the
wake-up jitter. With ``overrun="stop"`` a missed deadline raises
``DeadlineMissed``; with ``continue`` (the default) it is counted.
"""
from __future__ import annotations

import time
from typing import Callable

import numpy as np

from .component import ComponentError


class DeadlineMissed(ComponentError):
    """The co-simulation fell behind the wall clock and the policy is to stop.

    A ComponentError, so that the master stops on it as on a failed component:
    safe state, partial results, one-line reason.
    """


OVERRUN_POLICIES = ("continue", "stop")


class RealTimePacer:
    def __init__(self, *, speed: float = 1.0, overrun: str = "continue", tolerance: float = 0.0,
                 spin: float = 2e-4, clock: Callable[[], float] = time.perf_counter,
                 sleep: Callable[[float], None] = time.sleep):
        if overrun not in OVERRUN_POLICIES:
            raise ValueError(f"unknown overrun policy '{overrun}' (expected one of {', '.join(OVERRUN_POLICIES)})")
        if speed <= 0:
            raise ValueError("the real-time speed factor must be positive")
        self.speed = speed
        self.overrun = overrun
        self.tolerance = tolerance  # a step arriving later than this past its deadline is missed
        self.spin = spin
        self._clock = clock
        self._sleep = sleep
        self._t0 = 0.0
        self._wall0: float | None = None
        self._lateness: list[float] = []
        self._missed = 0
        self.startup_overrun = 0.0

    def start(self, t0: float) -> None:
        """Tie simulated time ``t0`` to now."""
        self._t0 = t0
        self._wall0 = self._clock()
        self._lateness.clear()
        self._missed = 0
        self.startup_overrun = 0.0

    def deadline(self, t_sim: float) -> float:
        return self._wall0 + (t_sim - self._t0) / self.speed

    def wait_until(self, t_sim: float) -> float:
        """Hold until the wall clock reaches ``t_sim``'s deadline; return the lateness [s]."""
        if self._wall0 is None:
            raise RuntimeError("RealTimePacer.wait_until() before start()")
        deadline = self.deadline(t_sim)
        now = arrival = self._clock()
        if not self._lateness and arrival > deadline:  # the start-up step: re-anchor the schedule
            self.startup_overrun = arrival - deadline
            self._wall0 += self.startup_overrun
            deadline = arrival
        if now < deadline:
            if deadline - now > self.spin:
                self._sleep(deadline - now - self.spin)
            while (now := self._clock()) < deadline:
                pass
        lateness = now - deadline
        self._lateness.append(lateness)
        if arrival - deadline > self.tolerance:
            self._missed += 1
            if self.overrun == "stop":
                raise DeadlineMissed(
                    f"step to t = {t_sim:g} s finished {lateness * 1e3:.3f} ms after its deadline")
        return lateness

    def summary(self) -> dict:
        """Lateness figures for summary.json (seconds)."""
        late = np.asarray(self._lateness)
        return {
            "realtime_speed": self.speed,
            "overrun_policy": self.overrun,
            "paced_steps": int(late.size),
            "lateness_mean_s": float(late.mean()) if late.size else 0.0,
            "lateness_p99_s": float(np.percentile(late, 99)) if late.size else 0.0,
            "lateness_max_s": float(late.max()) if late.size else 0.0,
            "missed_deadlines": self._missed,
            "startup_overrun_s": self.startup_overrun,
        }
