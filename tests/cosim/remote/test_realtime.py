"""The wall-clock pacer (on a simulated clock) and the hardware stand-in's real-time semantics."""
import time

import pytest

from flexlambda.cosim.master.component import ComponentError
from flexlambda.cosim.master.realtime import DeadlineMissed, RealTimePacer
from flexlambda.cosim.remote.emulator import MASS_PLANT, HilEmulator, Limit
from flexlambda.cosim.remote.server import HardwareFault


class FakeClock:
    """Time that passes only when slept, worked or polled (1 µs per poll), so the tests see no jitter."""

    def __init__(self, oversleep=0.0):
        self.now = 100.0
        self.oversleep = oversleep
        self.sleeps = []

    def __call__(self):
        self.now += 1e-6
        return self.now

    def sleep(self, seconds):
        self.sleeps.append(seconds)
        self.now += seconds + self.oversleep


def test_pacer_releases_each_step_at_its_deadline():
    clock = FakeClock(oversleep=5e-5)  # a kernel that wakes 50 µs late: the busy-wait covers it
    pacer = RealTimePacer(clock=clock, sleep=clock.sleep, spin=2e-4)
    pacer.start(0.0)
    start = clock.now
    for n in range(1, 101):
        clock.now += 3e-4  # the step's work
        lateness = pacer.wait_until(n * 1e-3)
        assert 0 <= lateness <= 2e-6
        assert clock.now - start == pytest.approx(n * 1e-3, abs=3e-6)
    summary = pacer.summary()
    assert summary["missed_deadlines"] == 0 and summary["paced_steps"] == 100
    assert summary["lateness_max_s"] <= 2e-6
    assert all(s == pytest.approx(1e-3 - 3e-4 - 2e-4, abs=1e-5) for s in clock.sleeps)


def test_pacer_counts_overruns_and_reports_lateness():
    clock = FakeClock()
    pacer = RealTimePacer(clock=clock, sleep=clock.sleep)
    pacer.start(0.0)
    for n in range(1, 101):
        clock.now += 2.5e-3 if n in (10, 50) else 1e-4  # two slow steps of 2.5 ms at a 1 ms step
        pacer.wait_until(n * 1e-3)
    summary = pacer.summary()
    assert summary["missed_deadlines"] >= 2
    assert summary["lateness_max_s"] == pytest.approx(1.5e-3, abs=1e-5)
    assert summary["lateness_p99_s"] <= summary["lateness_max_s"]
    assert summary["lateness_mean_s"] > 0


def test_pacer_stops_on_an_overrun_when_asked():
    clock = FakeClock()
    pacer = RealTimePacer(clock=clock, sleep=clock.sleep, overrun="stop")
    pacer.start(0.0)
    pacer.wait_until(1e-3)
    clock.now += 5e-3
    with pytest.raises(DeadlineMissed, match="after its deadline"):
        pacer.wait_until(2e-3)
    assert isinstance(DeadlineMissed("x"), ComponentError)  # the master stops on it like on a failed component
    with pytest.raises(ValueError):
        RealTimePacer(overrun="sometimes")


def test_pacer_on_the_real_clock_keeps_time():
    pacer = RealTimePacer()
    start = time.perf_counter()
    pacer.start(0.0)
    for n in range(1, 51):
        pacer.wait_until(n * 1e-3)
    assert time.perf_counter() - start >= 0.05  # never early; how late depends on the machine


FORCE_LIMITS = [Limit("u", -1e3, 1e3), Limit("F_ext", -1e3, 1e3)]


def _emulator(**options):
    emulator = HilEmulator(MASS_PLANT, period=1e-3, limits=FORCE_LIMITS, **options)
    vr = {name: v.value_reference for name, v in emulator.variables.items()}
    emulator.instantiate()
    emulator.set_real([vr["mass"]], [2.0])
    emulator.setup_experiment(0.0)
    emulator.enter_initialization_mode()
    emulator.started = time.perf_counter()  # the plant's time 0 is no earlier than this
    emulator.exit_initialization_mode()
    return emulator, vr


def test_emulator_do_step_waits_for_the_wall_clock():
    emulator, vr = _emulator(watchdog=None)
    try:
        emulator.do_step(0.0, 0.05)
        assert time.perf_counter() - emulator.started >= 0.05  # the plant cannot be ahead of the wall clock
        assert emulator.get_real([vr["hil_time"]])[0] >= 0.05 - 1e-9
        time.sleep(0.2)  # the master falls behind; the plant does not wait for it
        start = time.perf_counter()
        emulator.do_step(0.05, 0.05)  # long past: returns without waiting
        assert time.perf_counter() - start < 0.1
        # ... and reports the sample latched at the cycle it asked about, not the newest one
        assert emulator.get_real([vr["hil_time"]])[0] == pytest.approx(0.1, abs=1e-9)
        assert emulator._time >= 0.2  # the plant ran on meanwhile
    finally:
        emulator.free()


def test_emulator_holds_the_last_input():
    emulator, vr = _emulator(watchdog=None)
    try:
        emulator.set_real([vr["u"]], [4.0])  # 2 m/s² on the 2 kg mass, from the next plant step on
        emulator.do_step(0.0, 0.1)
        t, v = emulator.get_real([vr["hil_time"], vr["v"]])
        assert 2.0 * (t - 0.1) <= v <= 2.0 * t + 1e-12
        assert emulator.get_real([vr["u"]]) == [4.0]
        with pytest.raises(ComponentError, match="cannot be set now"):
            emulator.set_real([vr["mass"]], [1.0])  # a parameter, once running
    finally:
        emulator.free()


def test_emulator_watchdog_latches_a_fault_and_zeroes_the_drive():
    emulator, vr = _emulator(watchdog=0.1)
    try:
        emulator.set_real([vr["u"]], [1.0])
        emulator.do_step(0.0, 0.02)
        time.sleep(0.4)  # the master goes silent
        with pytest.raises(HardwareFault, match="watchdog"):
            emulator.do_step(0.02, 0.001)
        v_first = emulator.get_real([vr["v"]])[0]
        time.sleep(0.05)
        assert emulator.get_real([vr["v"]])[0] == v_first  # no drive force: the mass coasts
        assert emulator.get_integer([vr["hil_fault"]]) == [1]
    finally:
        emulator.free()


def test_emulator_limits_name_known_connectors():
    with pytest.raises(ValueError, match="not an input or output"):
        HilEmulator(MASS_PLANT, limits=[Limit("torque", -1, 1)])


def test_emulator_with_a_latency_applies_a_steps_commands_that_many_cycles_after_it():
    """--latency 2: the force sent with the step at t acts from t + 2 cycles, not at once; a command sent
    without a step (a safe command) acts within latency + 1 cycles."""
    emulator, vr = _emulator(watchdog=None, latency=2)
    try:
        emulator.set_real([vr["u"]], [4.0])  # 2 m/s² on the 2 kg mass
        v = []
        for k in range(5):
            emulator.do_step(k * 1e-3, 1e-3)
            v.append(emulator.get_real([vr["v"]])[0])  # at (k + 1) ms
        assert v[0] == v[1] == 0.0  # cycles 0 and 1: the initial zero force
        assert v[2] == pytest.approx(2e-3) and v[4] == pytest.approx(6e-3)  # from cycle 2 on
        emulator.set_real([vr["u"]], [0.0])  # no step follows it
        sent = emulator._pending_since  # the plant's time when it was sent
        time.sleep(0.03)  # more than latency + 1 cycles
        # the samples (kept per cycle) 4 and 14 cycles after it was sent: the mass coasts in between
        emulator.do_step(sent + 3e-3, 1e-3)
        first = emulator.get_real([vr["v"]])[0]
        emulator.do_step(sent + 13e-3, 1e-3)
        assert emulator.get_real([vr["v"]])[0] == first > 6e-3  # the safe command acted
    finally:
        emulator.free()
    with pytest.raises(ValueError, match="latency"):
        HilEmulator(MASS_PLANT, limits=FORCE_LIMITS, latency=-1)
