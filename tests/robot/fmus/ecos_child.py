"""Run an .ssp archive in Ecos (ecospy) in a child process: the EE path at every communication point.

Ecos loads the Python FMUs into the interpreter that drives it; in a child a
failure or an abort at exit shows up as an exit status. Ecos applies a
component's parameter set only when its name is given at initialization.
"""
from __future__ import annotations

import json
import subprocess
import sys

_CHILD = r'''
import json, sys
from ecospy.EcosSimulation import EcosSimulation

request = json.loads(sys.argv[1])
sim = EcosSimulation(step_size=request["step"], ssp_path=request["ssp"])
sim.init(parameter_set=request["parameter_set"])
series = {name: [sim.get_real(name)] for name in request["record"]}
for _ in range(request["steps"]):
    sim.step()
    for name in request["record"]:
        series[name].append(sim.get_real(name))
sim.terminate()
sim.free()
print(json.dumps(series))
'''


def run_ecos(ssp, *, step: float, steps: int, parameter_set: str | None, record: list[str],
             timeout: float = 600) -> tuple[int, str, dict | None]:
    """(exit status, stderr, {COMPONENT::VARIABLE: values at 0, step, ..., steps * step})."""
    request = {"ssp": str(ssp), "step": step, "steps": steps, "parameter_set": parameter_set, "record": record}
    result = subprocess.run([sys.executable, "-c", _CHILD, json.dumps(request)], capture_output=True, text=True,
                            timeout=timeout, check=False)
    lines = result.stdout.strip().splitlines()
    try:
        series = json.loads(lines[-1]) if lines else None
    except json.JSONDecodeError:
        series = None
    return result.returncode, result.stderr, series
