"""Cost of the bare master loop: microseconds per communication step and the share of the loop's
wall time spent outside the FMUs' doStep, with the compiled step loop and with the Python one.

    python bench/bench_cosim_overhead.py [--steps N]

Two systems whose FMUs do almost nothing, so what is measured is the master
and the FMI calls: the C test FMUs (two masses and a spring, 3 FMUs, 4
get/set calls a step) and a ring of four pythonfmu FMUs that echo their input
(8 get/set calls a step, through pythonfmu 0.7.0's C wrapper: its floor).
"""
import argparse
import os
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "cosim"))

from conftest import CFMUs  # noqa: E402  (the tests' builder of the C FMUs)
from cosim_ssd import two_masses, write_ssd  # noqa: E402

from flexlambda.cosim.run import cosimulate  # noqa: E402

ECHO = textwrap.dedent('''
    from pythonfmu import Fmi2Causality, Fmi2Slave, Real


    class Echo(Fmi2Slave):
        """y = u, as cheap as a pythonfmu FMU gets."""

        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            self.u = self.y = 0.0
            self.register_variable(Real("u", causality=Fmi2Causality.input, start=0.0))
            self.register_variable(Real("y", causality=Fmi2Causality.output, initial="exact", start=0.0))

        def get_real(self, vrs):
            return [self.y]

        def set_real(self, vrs, values):
            self.u = values[0]

        def do_step(self, t, h):
            self.y = self.u
            return True
''')


def echo_ring(folder: Path) -> Path:
    (folder / "Echo.py").write_text(ECHO)
    subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", "Echo.py", "-d", "."], cwd=folder,
                   check=True, capture_output=True)
    io = [("u", "input", None), ("y", "output", None)]
    components = {f"e{i}": (folder / "Echo.fmu", io, {}) for i in range(4)}
    return write_ssd(folder / "ring", components, [(f"e{i}.y", f"e{(i + 1) % 4}.u") for i in range(4)])


def measure(ssd: Path, step: float, steps: int, algorithm: str, native: bool, repeat: int = 3) -> dict:
    os.environ["FLEXLAMBDA_NATIVE_LOOP"] = "1" if native else "0"
    runs = [cosimulate(ssd, step=step, stop=steps * step, algorithm=algorithm).summary for _ in range(repeat)]
    return min(runs, key=lambda s: s["loop_wall_time_s"])


def line(label: str, s: dict) -> str:
    loop = s["loop_wall_time_s"]
    do_step = sum(t["doStep_s"] for t in s["timing"].values())
    extra = f", {s['iterations_total'] / s['steps']:.2f} iterations/step" if "iterations_total" in s else ""
    return (f"  {label:28s} {loop / s['steps'] * 1e6:7.1f} us/step, outside doStep "
            f"{100 * (1 - do_step / loop):5.1f} % of the loop, real-time factor {s['real_time_factor']:.0f}{extra}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20000)
    args = parser.parse_args()
    step = 1e-4
    with tempfile.TemporaryDirectory() as tmp:
        cache = Path(tmp) / "fmus"
        cache.mkdir()
        systems = {"two masses + spring (3 C FMUs)": two_masses(Path(tmp) / "sys", CFMUs(cache)),
                   "ring of 4 echoing pythonfmu FMUs": echo_ring(Path(tmp))}
        for title, ssd in systems.items():
            print(f"{title}, {args.steps} steps of {step:g} s, best of 3")
            for algorithm in ("jacobi", "gauss-seidel"):
                for native in (True, False):
                    s = measure(ssd, step, args.steps, algorithm, native)
                    print(line(f"{algorithm}, {s['loop']} loop", s))
            if "C FMUs" in title:  # the echo FMUs cannot roll back
                print(line("iterative, python loop", measure(ssd, step, args.steps // 4, "iterative", False)))


if __name__ == "__main__":
    main()
