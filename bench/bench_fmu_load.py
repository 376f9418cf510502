"""Load + instantiate + initialize time of FMUs, warm, as a host without flexlambda sees it.

Usage: python bench/bench_fmu_load.py [FMU ...]   (default: builds the toy FMUs of tests/cosim/slaves)

Each FMU is loaded in a fresh interpreter that cannot import flexlambda (as a
third-party host would); the figure per FMU is the best of --repeat runs of
extract + read modelDescription + dlopen + fmi2Instantiate + setup +
enter/exit initialization, after one warm-up run that fills the OS caches.
Also prints the total for all FMUs loaded one after the other in one
process (the co-simulation case; target for the four robot FMUs: <= 2 s).
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "cosim"))

from fmu_helpers import SLAVES, run_isolated  # noqa: E402

LOAD = """
import json, time
t0 = time.perf_counter()
import fmpy
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
t_import = time.perf_counter() - t0
times = {}
for path in sys.argv[1:]:
    t = time.perf_counter()
    md = read_model_description(path)
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(path), modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName="bench")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    times[path] = time.perf_counter() - t
print(json.dumps({"import_fmpy": t_import, "times": times}))
"""


def measure(paths: list[str]) -> dict:
    result = run_isolated(LOAD, *paths)
    if result.returncode != 0:
        raise SystemExit(f"loading failed: {result.stderr.strip().splitlines()[-1]}")
    return json.loads(result.stdout)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("fmus", nargs="*")
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        paths = args.fmus
        if not paths:
            from flexlambda.cosim.fmu.builder import build_fmu

            paths = [str(build_fmu(SLAVES / name, tmp)) for name in ("Integrator.py", "Failing.py")]
        measure(paths)  # warm-up
        single = {p: min(measure([p])["times"][p] for _ in range(args.repeat)) for p in paths}
        together = min(sum(measure(paths)["times"].values()) for _ in range(args.repeat))
    for path, seconds in single.items():
        print(f"{Path(path).name:28s} load+instantiate+initialize {seconds * 1e3:8.1f} ms (alone, best of {args.repeat})")
    print(f"{'all ' + str(len(paths)) + ' in one process':28s} load+instantiate+initialize {together * 1e3:8.1f} ms "
          f"(total, best of {args.repeat})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
