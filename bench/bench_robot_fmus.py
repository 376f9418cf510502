"""Load + instantiate + initialize time of the robot's four FMUs, warm (target: <= 2 s in total).

Usage: python bench/bench_robot_fmus.py [--build DIR] [--repeat N]

Uses the FMUs in DIR (default: build/, built with `flexlambda build` first if
missing) and bench_fmu_load.py's measurement: each FMU loaded in a fresh
interpreter that cannot import flexlambda, after a warm-up run; alone, and all
four one after the other in one process (the co-simulation case, where the
later FMUs find numpy, scipy and the bundled package already imported).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))

from bench_fmu_load import measure  # noqa: E402

ORDER = ("Controller", "EndEffectorLoad", "LuGreFriction", "LambdaRobot")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--build", default=str(ROOT / "build"))
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    paths = [str(Path(args.build) / f"{name}.fmu") for name in ORDER]
    if not all(Path(p).is_file() for p in paths):
        from flexlambda.robot.fmus.build_command import build_all

        build_all(args.build)
    measure(paths)  # warm-up: OS caches, the user's feedforward cache is not involved
    single = {p: min(measure([p])["times"][p] for _ in range(args.repeat)) for p in paths}
    runs = [measure(paths)["times"] for _ in range(args.repeat)]
    best = min(runs, key=lambda times: sum(times.values()))
    for path in paths:
        print(f"{Path(path).name:22s} alone {single[path] * 1e3:8.1f} ms   in sequence {best[path] * 1e3:8.1f} ms")
    total = sum(best.values())
    print(f"{'all four, one process':22s} total {total * 1e3:8.1f} ms (best of {args.repeat}; target <= 2000 ms)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
