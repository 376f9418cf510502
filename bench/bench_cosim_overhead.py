"""Cost of the bare master loop: microseconds per communication step and the share of the loop's
wall time spent outside the FMUs' doStep, with the compiled step loop and with the Python one.

    python bench/bench_cosim_overhead.py [--steps N]

Two systems whose FMUs do almost nothing, so what is measured is the master
and the FMI calls: the C test FMUs (two masses and a spring, 3 FMUs, 4
get/set calls a step) and a ring of four pythonfmu FMUs that echo their input
(8 get/set calls a step, through pythonfmu 0.7.0's C wrapper: its floor).

A third system is the robot's loop with nothing of ours in its get and set:
four pythonfmu FMUs with the robot FMUs' batch sizes (the plant 6 in / 13
out, the controller 10 / 7, the friction 2 / 2, the load 0 / 2), whose
get_real returns a stored list and set_real stores the one it is given,
and whose doStep runs numpy work for about as long as the robot FMUs' do
(about 40 us a step in all). Its share outside doStep is what pythonfmu's
wrapper leaves for such a loop at 1 ms, Gauss-Seidel.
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

from flexlambda.cosim.master.run import cosimulate  # noqa: E402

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


# The robot's FMUs as their batches and step times, with the cheapest get/set pythonfmu allows.
ROBOT_SHAPED = textwrap.dedent('''
    import numpy as np
    from pythonfmu import Fmi2Causality, Fmi2Slave, Real

    N_IN, N_OUT, WORK = {n_in}, {n_out}, {work}


    class {name}(Fmi2Slave):
        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            self.u, self.y = [0.0] * N_IN, [0.0] * N_OUT
            for i in range(N_IN):
                self.register_variable(Real(f"u{{i}}", causality=Fmi2Causality.input, start=0.0,
                                            getter=lambda i=i: self.u[i],
                                            setter=lambda v, i=i: self.u.__setitem__(i, v)))
            for i in range(N_OUT):
                self.register_variable(Real(f"y{{i}}", causality=Fmi2Causality.output, initial="exact",
                                            start=0.0, getter=lambda i=i: self.y[i]))
            self.a, self.x = 0.5 * np.eye(8), np.ones(8)

        def get_real(self, vrs):
            return self.y

        def set_real(self, vrs, values):
            self.u = values

        def do_step(self, t, h):
            x = self.x
            for _ in range(WORK):
                x = np.tanh(self.a @ x + 0.1)
            self.x = x
            s = float(x[0]) + sum(self.u)
            self.y = [s + i for i in range(N_OUT)]
            return True
''')


def robot_shaped(folder: Path) -> tuple[Path, list[str]]:
    """The four stand-ins wired like the robot (plant -> controller, friction; all -> plant)."""
    shapes = {"plant": (6, 13, 2), "controller": (10, 7, 3), "friction": (2, 2, 0), "load": (0, 2, 0)}
    components = {}
    for name, (n_in, n_out, work) in shapes.items():
        cls = f"Shaped{name.capitalize()}"
        (folder / f"{cls}.py").write_text(ROBOT_SHAPED.format(name=cls, n_in=n_in, n_out=n_out, work=work))
        subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", f"{cls}.py", "-d", "."], cwd=folder,
                       check=True, capture_output=True)
        io = [(f"u{i}", "input", None) for i in range(n_in)] + [(f"y{i}", "output", None) for i in range(n_out)]
        components[name] = (folder / f"{cls}.fmu", io, {})
    connections = [(f"plant.y{i}", f"controller.u{i}") for i in range(10)]
    connections += [("plant.y10", "friction.u0"), ("plant.y11", "friction.u1")]
    connections += [(f"{source}.y{j}", f"plant.u{2 * k + j}")
                    for k, source in enumerate(("controller", "friction", "load")) for j in (0, 1)]
    record = [f"plant.y{i}" for i in range(13)] + [f"controller.y{i}" for i in range(7)]
    return write_ssd(folder / "shaped", components, connections), record


def measure(ssd: Path, step: float, steps: int, algorithm: str, native: bool, repeat: int = 3,
            record: list[str] | None = None) -> dict:
    os.environ["FLEXLAMBDA_NATIVE_LOOP"] = "1" if native else "0"
    runs = [cosimulate(ssd, step=step, stop=steps * step, algorithm=algorithm, record=record).summary
            for _ in range(repeat)]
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
        ssd, record = robot_shaped(Path(tmp))
        print("the robot's four FMUs as batch sizes and doStep times, get/set at pythonfmu's floor, "
              "900 steps of 1 ms, best of 5")
        s = measure(ssd, 1e-3, 900, "gauss-seidel", True, repeat=5, record=record)
        print(line(f"gauss-seidel, {s['loop']} loop", s))
        print("  us per step, doStep / get / set: " + ", ".join(
            f"{name} {t['doStep_s'] / s['steps'] * 1e6:.1f} / {t['get_s'] / s['steps'] * 1e6:.2f} / "
            f"{t['set_s'] / s['steps'] * 1e6:.2f}" for name, t in s["timing"].items()))


if __name__ == "__main__":
    main()
