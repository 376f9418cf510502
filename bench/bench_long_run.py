"""A long run's memory and progress: ``flexlambda run --stop 1000`` at 1 ms (a million steps).

Runs the robot's closed loop (or, with ``--system oscillator``, the core's two C masses on a
spring) as a whole process on a pseudo-terminal, samples its resident memory every 0.2 s, and
prints the peak, the rows on disk and whether the progress line appeared. Target: under 150 MB,
whatever the run's length (the rows are streamed to result.csv; the recorder holds 0.1 s of them).

Usage: python bench/bench_long_run.py [--stop 1000] [--system robot|oscillator] [--ssp BUILT.ssp]
"""
from __future__ import annotations

import argparse
import os
import pty
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def rss_mb(pid: int) -> float:
    try:
        for line in open(f"/proc/{pid}/status"):
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    return 0.0


def oscillator(folder: Path) -> Path:
    sys.path.insert(0, str(ROOT / "tests" / "cosim"))
    from conftest import CFMUs  # the tests' builder of the C FMUs
    from cosim_ssd import two_masses

    cache = folder / "c_fmus"
    cache.mkdir(exist_ok=True)
    return two_masses(folder / "sys", CFMUs(cache), stop=1.0)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stop", type=float, default=1000.0)
    parser.add_argument("--system", choices=("robot", "oscillator"), default="robot")
    parser.add_argument("--ssp", help="the robot's built .ssp (default: flexlambda's default system)")
    args = parser.parse_args()
    folder = Path(tempfile.mkdtemp(prefix="bench_long_run_"))
    if args.system == "robot":
        command = [sys.executable, "-m", "flexlambda.cli", "run", "--scenario", "combined",
                   "--controller", "nlc-dob", *(["--ssp", args.ssp] if args.ssp else [])]
    else:
        command = [sys.executable, "-m", "flexlambda.cosim", "run", "--ssp", str(oscillator(folder))]
    out = folder / "out"
    leader, follower = pty.openpty()
    started = time.monotonic()
    child = subprocess.Popen([*command, "--stop", str(args.stop), "--out", str(out)], stdout=subprocess.PIPE,
                             stderr=follower, text=True)
    os.close(follower)
    screen = []
    reader = threading.Thread(target=lambda: _drain(leader, screen), daemon=True)
    reader.start()
    peak = 0.0
    while child.poll() is None:
        peak = max(peak, rss_mb(child.pid))
        time.sleep(0.2)
    wall = time.monotonic() - started
    reader.join(timeout=2)
    os.close(leader)
    rows = sum(1 for _ in open(out / "result.csv")) - 1 if (out / "result.csv").exists() else 0
    progress = b"t = " in b"".join(screen) and b"%)" in b"".join(screen)
    print(f"{args.system}: --stop {args.stop:g} at 1 ms, exit {child.returncode}, {wall:.1f} s wall, "
          f"{rows} rows on disk")
    print(f"peak resident memory {peak:.1f} MB (target < 150 MB: {'met' if peak < 150 else 'MISSED'}); "
          f"progress shown on the terminal: {'yes' if progress else 'NO'}")
    return 0 if child.returncode == 0 else 1


def _drain(fd: int, into: list) -> None:
    while True:
        try:
            chunk = os.read(fd, 4096)
        except OSError:
            return
        if not chunk:
            return
        into.append(chunk)


if __name__ == "__main__":
    sys.exit(main())
