"""Wall time of `flexlambda paper`: its co-simulations with their references, figures and table.

Builds the FMUs first (timed apart: `flexlambda paper` reuses an up-to-date
build), then runs the command as a user would, in a fresh process, and prints
the time of its runs (the study's own clock: the warm workers' start to the
last run back) against the target of 5 s per 16 runs, the end-to-end time
(figures and tables included), the CPU time of the whole process tree (which
moves less with the machine's other load), and the sums of the runs' own
wall times (how well the worker processes share the cores).

    .venv/bin/python bench/bench_paper.py [--workers N] [--reference-only]
"""
from __future__ import annotations

import argparse
import csv
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

TARGET_PER_16_S = 5.0  # the runs' wall time per 16 co-simulations and their references (issue 17)


def _children_cpu() -> float:
    import resource

    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _sensor_rows(folder: Path) -> list[dict]:
    path = folder / "paper" / "summary_sensors.csv"
    if not path.is_file():
        return []
    with open(path, newline="") as handle:
        return list(csv.DictReader(handle))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--reference-only", action="store_true")
    args = parser.parse_args()
    flexlambda = [sys.executable, "-m", "flexlambda.cli"]
    with tempfile.TemporaryDirectory(prefix="bench_paper_") as tmp:
        tmp = Path(tmp)
        command = [*flexlambda, "paper", "--out", str(tmp / "paper"), "--workers", str(args.workers),
                   "--no-progress"]
        if args.reference_only:
            command.append("--reference-only")
        else:
            start = time.perf_counter()
            subprocess.run([*flexlambda, "build", "--out", str(tmp / "build")], check=True, capture_output=True)
            print(f"flexlambda build (not part of the target): {time.perf_counter() - start:.1f} s")
            command += ["--ssp", str(tmp / "build" / "LambdaRobot.ssp")]
        start, cpu_before = time.perf_counter(), _children_cpu()
        child = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        stdout, stderr = child.communicate()
        wall = time.perf_counter() - start
        cpu = _children_cpu() - cpu_before  # the workers were joined by the command: their time is in
        if child.returncode != 0:
            print(stderr, file=sys.stderr)
            return child.returncode
        with open(tmp / "paper" / "summary.csv", newline="") as handle:
            rows = list(csv.DictReader(handle))
        cosims = [r for r in rows if r["wall_time_cosim_s"] not in ("not run", "failed")]
        ref_sum = sum(float(r["wall_time_reference_s"]) for r in rows)
        cosim_sum = sum(float(r["wall_time_cosim_s"]) for r in cosims)
        found = re.search(r"^(\d+) runs in ([0-9.]+) s", stdout, re.MULTILINE)
        tasks, runs_s = (int(found.group(1)), float(found.group(2))) if found else (0, float("nan"))
        sensor_cosims = sum(1 for r in _sensor_rows(tmp) if r["cosim_e_abs_max_mm"] not in ("not run", "failed"))
        cosim_count = len(cosims) + sensor_cosims
        target = TARGET_PER_16_S * max(cosim_count, 1) / 16
        print(f"load average {os.getloadavg()[0]:.1f}, {os.cpu_count()} cores, {args.workers} workers")
        print(f"runs: {tasks} tasks, each a reference, {cosim_count} of them with their co-simulation")
        print(f"sum of the runs' wall times (the grid's): references {ref_sum:.1f} s, co-simulations {cosim_sum:.1f} s")
        print(f"the study's runs: {runs_s:.1f} s (target <= {target:.1f} s, 5 s per 16 co-simulations: "
              f"{'met' if runs_s <= target else 'NOT met'})")
        print(f"flexlambda paper end to end: {wall:.1f} s wall, {cpu:.1f} s CPU (the process and its workers)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
