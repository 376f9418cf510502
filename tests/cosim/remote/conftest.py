"""Helpers for the remote-component tests: an oscillator SSD and the command line in a child.

The servers themselves come from the suite's ``servers`` fixture (tests/conftest.py).
"""
import os
import subprocess
import sys
import time
from pathlib import Path

from cosim_ssd import write_ssd

MASS_CONNECTORS = [("F", "input", "N"), ("x", "output", "m"), ("v", "output", "m/s")]
SPRING_CONNECTORS = [("x1", "input", "m"), ("v1", "input", "m/s"), ("F1", "output", "N")]


def write_oscillator(directory: Path, mass: str, spring: str, stop: float = 2.0) -> Path:
    """A mass (2 kg, from 0.1 m) on a damped spring (50 N/m, 0.5 N.s/m), from the C test FMUs or their
    remote addresses."""
    return write_ssd(directory, {
        "mass": (mass, MASS_CONNECTORS, {"m": 2.0, "x0": 0.1}),
        "spring": (spring, SPRING_CONNECTORS, {"k": 50.0, "d": 0.5}),
    }, [("mass.x", "spring.x1"), ("mass.v", "spring.v1"), ("spring.F1", "mass.F")], name="oscillator", stop=stop)


def run_cli(*args: str, timeout: float = 60.0) -> tuple[subprocess.CompletedProcess, float]:
    start = time.monotonic()
    done = subprocess.run([sys.executable, "-m", "flexlambda.cosim", *args], capture_output=True, text=True,
                          timeout=timeout, env={**os.environ, "PYTHONUNBUFFERED": "1"})
    return done, time.monotonic() - start
