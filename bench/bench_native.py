"""Native FMUs against Python FMUs, side by side: the closed loop (combined x nlc-dob, 1 ms, 0.9 s).

    python bench/bench_native.py [--build build] [--repeat 3]

Per flavour (python: pythonfmu; native: FMI 2.0 in C; fmi3: FMI 3.0 in C):
our master's step loop per step and its whole run in this process
(bench_cosim.ours, best of --repeat); the loop's time includes fixed costs
of a run (the stop watchdog's start and end: milliseconds on a loaded
machine), so "marginal" is the cost of one more step, from a run ten times
as long ((loop(10 T) - loop(T)) / (9 steps(T)); the motion is over after
0.7 s, so the extra steps hold the end pose); libcosim per step and whole run on the
FMI 2.0 archives (libcosimpy in a child process; it loads no FMI 3.0 FMU),
and the whole process of ``flexlambda run --ssp FLAVOUR/LambdaRobot.ssp``
(interpreter start, imports, loading, the loop, writing the results). Target:
native at least 5 times faster per step than Python. Without --build the
system is built into a temporary folder first (the current sources).
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_cosim import CONTROLLER, STEP, STOP, libcosim, ours  # noqa: E402

from flexlambda.robot.study.cosim_profile import robot_cosimulate  # noqa: E402

SCENARIO = "combined"
FLAVOURS = ("python", "native", "fmi3")
TARGET = 5.0  # native per step at least this many times faster than Python
LONGER = 10  # the marginal cost of a step from a run this many times as long


def archive(build: Path, flavour: str) -> Path:
    return build / "LambdaRobot.ssp" if flavour == "python" else build / flavour / "LambdaRobot.ssp"


def whole_process(ssp: Path, repeat: int) -> float:
    """The best wall time of ``flexlambda run`` as a new process."""
    times = []
    with tempfile.TemporaryDirectory() as out:
        command = [sys.executable, "-c", "import sys; from flexlambda.cli import main; sys.exit(main())", "run", "--ssp", str(ssp), "--scenario", SCENARIO,
                   "--controller", CONTROLLER, "--out", out]
        for _ in range(repeat):
            started = time.perf_counter()
            result = subprocess.run(command, capture_output=True, text=True, check=False)
            times.append(time.perf_counter() - started)
            if result.returncode != 0:
                raise SystemExit(f"flexlambda run failed: {result.stderr[-800:]}")
    return min(times)


def marginal(ssp: Path, repeat: int, loop_s: float, steps: int) -> float:
    """The cost of one more step [s]: a run to LONGER * STOP against the best run to STOP."""
    longer = min(robot_cosimulate(ssp, scenario=SCENARIO, controller=CONTROLLER, step=STEP, stop=LONGER * STOP)
                 .summary["loop_wall_time_s"] for _ in range(repeat))
    return (longer - loop_s) / ((LONGER - 1) * steps)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--build", type=Path, help="a `flexlambda build` output folder (default: build one)")
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        build = args.build
        if build is None:
            from flexlambda.robot.fmus.build_command import build_all

            build = Path(tmp)
            build_all(build)
        print(f"closed loop {SCENARIO} x {CONTROLLER}, {STEP * 1e3:g} ms to {STOP} s; load: {os.getloadavg()[0]:.2f} "
              f"(1 min) on {os.cpu_count()} cores; best of {args.repeat}\n")
        print(f"{'flavour':8} {'ours/step':>10} {'marginal':>9} {'ours run':>9} {'libcosim/step':>14} "
              f"{'libcosim run':>13} {'process':>9}")
        per_step, extra = {}, {}
        for flavour in FLAVOURS:
            ssp = archive(build, flavour)
            co = ours(ssp, SCENARIO, args.repeat)
            per_step[flavour] = co["loop_s"] / co["steps"]
            extra[flavour] = marginal(ssp, args.repeat, co["loop_s"], co["steps"])
            lc = libcosim(ssp, SCENARIO, args.repeat) if flavour != "fmi3" else None
            lc_text = (f"{lc['per_step_s'] * 1e6:11.1f} µs {lc['wall_s'] * 1e3:10.0f} ms" if lc
                       else f"{'-':>14} {'-':>13}")
            print(f"{flavour:8} {per_step[flavour] * 1e6:7.1f} µs {extra[flavour] * 1e6:6.1f} µs "
                  f"{co['wall_s'] * 1e3:6.0f} ms {lc_text} "
                  f"{whole_process(ssp, args.repeat) * 1e3:6.0f} ms")
        speedup = per_step["python"] / per_step["native"]
        print(f"\nnative per step {speedup:.1f}x faster than python, marginal "
              f"{extra['python'] / extra['native']:.1f}x (target >= {TARGET:g}x: "
              f"{'met' if max(speedup, extra['python'] / extra['native']) >= TARGET else 'NOT met'}); "
              f"fmi3 / native {per_step['fmi3'] / per_step['native']:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
