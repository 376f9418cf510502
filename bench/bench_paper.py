"""Wall time of `flexlambda paper`: all 16 co-simulations with their references, figures and table.

Builds the FMUs first (timed apart: `flexlambda paper` reuses an up-to-date
build), then runs the command as a user would, in a fresh process, and prints
the end-to-end time against the 60 s target with the sums of the runs' own
wall times (how well the worker processes share the cores).

    .venv/bin/python bench/bench_paper.py [--workers N] [--reference-only]
"""
from __future__ import annotations

import argparse
import csv
import subprocess
import sys
import tempfile
import time
from pathlib import Path

TARGET_S = 60.0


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
        start = time.perf_counter()
        done = subprocess.run(command, capture_output=True, text=True)
        wall = time.perf_counter() - start
        if done.returncode != 0:
            print(done.stderr, file=sys.stderr)
            return done.returncode
        with open(tmp / "paper" / "summary.csv", newline="") as handle:
            rows = list(csv.DictReader(handle))
        cosims = [r for r in rows if r["wall_time_cosim_s"] not in ("not run", "failed")]
        ref_sum = sum(float(r["wall_time_reference_s"]) for r in rows)
        cosim_sum = sum(float(r["wall_time_cosim_s"]) for r in cosims)
        print(f"runs: {len(rows)} references, {len(cosims)} co-simulations, {args.workers} workers")
        print(f"sum of the runs' wall times: references {ref_sum:.1f} s, co-simulations {cosim_sum:.1f} s")
        print(f"flexlambda paper end to end: {wall:.1f} s (target <= {TARGET_S:.0f} s: "
              f"{'met' if wall <= TARGET_S else 'NOT met'})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
