"""Run an .ssp archive in libcosim (libcosimpy) in a child process: its recorded outputs and timings.

libcosim loads the Python FMUs into the interpreter that drives it; in a
child process a failure (or an abort when the FMU libraries are unloaded)
cannot take pytest or the benchmark with it, and shows up as an exit status.
Used by tests/robot/fmus/test_libcosim.py and bench/bench_cosim.py.

libcosim applies only the first parameter binding of each component and
none at system level, so a scenario (``COMPONENT.VARIABLE`` values) is given
here as initial values, set by the variable's type.
"""
from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import dataclass

_CHILD = r'''
import gc, json, sys, time
from libcosimpy.CosimEnums import CosimVariableType
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
from libcosimpy.CosimObserver import CosimObserver

request = json.loads(sys.argv[1])
log_output_level(CosimLogLevel.WARNING)
NS = 1_000_000_000
step_ns = round(request["step"] * NS)
steps = round(request["stop"] / request["step"])
t0 = time.perf_counter()
execution = CosimExecution.from_ssp_file(request["ssp"], step_size=step_ns)
load_s = time.perf_counter() - t0
index = {info.name.decode(): info.index for info in execution.slave_infos()}
variables = {c: {v.name.decode(): v for v in execution.slave_variables(i)} for c, i in index.items()}

def variable(full):
    component, _, name = full.partition(".")
    return index[component], variables[component][name]

setters = {CosimVariableType.REAL.value: execution.real_initial_value,
           CosimVariableType.INTEGER.value: execution.integer_initial_value,
           CosimVariableType.BOOLEAN.value: execution.boolean_initial_value,
           CosimVariableType.STRING.value: execution.string_initial_value}
for full, value in request["initial"].items():
    slave, v = variable(full)
    setters[v.type](slave, v.reference, value)
observer = CosimObserver.create_time_series(buffer_size=steps + 10)
execution.add_observer(observer)
for full in request["record"]:
    slave, v = variable(full)
    observer.start_time_series(slave, v.reference, CosimVariableType.REAL)
t0 = time.perf_counter()
ok = execution.step(1)  # initialization and the first step
first_s = time.perf_counter() - t0
t0 = time.perf_counter()
ok = ok and execution.simulate_until(steps * step_ns)
rest_s = time.perf_counter() - t0
series = {}
for full in request["record"]:
    slave, v = variable(full)
    times, _, values = observer.time_series_real_samples(slave, v.reference, 0, steps + 10)
    series[full] = values
    series["time"] = [t / NS for t in times]
status = execution.status()
sim_time = status.current_time / NS
# Destroy the execution (which frees and unloads the FMUs) while the interpreter
# is whole, not during its shutdown.
del execution
gc.collect()
del observer
gc.collect()
print(json.dumps({"ok": bool(ok), "load_s": load_s, "first_step_s": first_s, "rest_s": rest_s,
                  "steps": steps, "sim_time": sim_time, "series": series}))
'''


@dataclass
class LibcosimRun:
    returncode: int
    stderr: str
    ok: bool = False
    load_s: float = float("nan")  # from_ssp_file: unpack, load and instantiate the FMUs
    first_step_s: float = float("nan")  # initialization and the first step
    rest_s: float = float("nan")  # the remaining steps - 1 steps
    steps: int = 0
    sim_time: float = float("nan")
    series: dict | None = None


def run_libcosim(ssp, *, step: float, stop: float, initial: dict | None = None,
                 record: list[str] = (), timeout: float = 600) -> LibcosimRun:
    """libcosim's fixed-step run of ``ssp`` to ``stop``; ``record`` names COMPONENT.VARIABLE reals.

    The series hold the values at 0, step, ..., stop - step (libcosim's time
    series observer reports the state at the start of each step).
    """
    request = {"ssp": str(ssp), "step": step, "stop": stop, "initial": dict(initial or {}),
               "record": list(record)}
    result = subprocess.run([sys.executable, "-c", _CHILD, json.dumps(request)], capture_output=True,
                            text=True, timeout=timeout)
    run = LibcosimRun(result.returncode, result.stderr)
    lines = result.stdout.strip().splitlines()
    if lines:
        try:
            for key, value in json.loads(lines[-1]).items():
                setattr(run, key, value)
        except json.JSONDecodeError:
            pass
    return run
