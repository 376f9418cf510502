"""Cost of the bare master loop on the C test FMUs: microseconds per communication step and the
share of the loop's wall time spent outside the FMUs' doStep.

    python bench/bench_cosim_overhead.py [--steps N]
"""
import argparse
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "cosim"))

from conftest import CFMUs  # noqa: E402  (the tests' builder of the C FMUs)
from cosim_ssd import two_masses  # noqa: E402

from flexlambda.cosim.run import cosimulate  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20000)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        cache = Path(tmp) / "fmus"
        cache.mkdir()
        build = CFMUs(cache)
        ssd = two_masses(Path(tmp) / "sys", build)
        step = 1e-4
        print(f"two masses + spring (3 C FMUs), {args.steps} steps of {step:g} s")
        for algorithm in ("jacobi", "gauss-seidel", "iterative"):
            s = cosimulate(ssd, step=step, stop=args.steps * step, algorithm=algorithm).summary
            loop = s["loop_wall_time_s"]
            do_step = sum(t["doStep_s"] for t in s["timing"].values())
            extra = f", {s['iterations_total'] / s['steps']:.2f} iterations/step" if algorithm == "iterative" else ""
            print(f"  {algorithm:13s} {loop / s['steps'] * 1e6:7.1f} us/step, "
                  f"outside doStep {100 * (1 - do_step / loop):5.1f} % of the loop, "
                  f"real-time factor {s['real_time_factor']:.0f}{extra}")


if __name__ == "__main__":
    main()
