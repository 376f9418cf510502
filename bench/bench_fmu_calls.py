"""Cost of one FMI call into each of the robot's pythonfmu FMUs, next to a trivial pythonfmu FMU's (the floor).

    python bench/bench_fmu_calls.py [--calls 4000] [--repeat 5]

The four FMUs are built from the current sources into a temporary folder and
hosted as the master hosts them (flexlambda.cosim.master.fmu_component.LocalFMU:
fmpy's loader, pythonfmu's C wrapper, the master's ctypes batch readers and
writers), initialized with the nominal closed loop's parameters. Per FMU:
microseconds per batched fmi2GetReal of all its outputs, fmi2SetReal of all
its inputs and fmi2DoStep(1 ms); each figure is the best over --repeat
blocks of --calls calls (the machine is shared; the least disturbed block
counts). The steps start at t = 0.5 s, with the friction sliding. The floor
is an FMU whose get_real returns a stored list, set_real stores the values
and do_step returns True: what ctypes and the C wrapper cost by themselves
for a batch of that size. "python" is our figure minus
the floor's for the same batch size, the part our Python code adds. The
"slave floor" is the same trivial FMU written as a StatefulSlave with slot
lists: what the base class adds by itself.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import textwrap
import time
from pathlib import Path
from typing import Callable

from flexlambda.cosim.master.fmu_component import LocalFMU
from flexlambda.robot.fmus.build_command import build_all
from flexlambda.cosim.fmu.builder import build_fmu
from flexlambda.robot.model.friction import LuGre, LuGreParameters
from flexlambda.robot.model.loads import EEForceParameters, ee_force_average
from flexlambda.robot.model.plant import Plant, equilibrium_state
from flexlambda.robot.model.robot import RobotModel
from flexlambda.robot.study.system import component_parameters

STEP = 1e-3
START = 0.5  # [s] the steps are timed from here: the motion and the load have started
SCENARIO, CONTROLLER = "combined", "nlc-dob"  # every block active: friction and load on
FRICTION_VELOCITIES = {"v1": 0.05, "v2": -0.03}  # [m/s] sliding: the bristle update's full path

FLOOR_SOURCE = textwrap.dedent('''
    from pythonfmu import Fmi2Causality, Fmi2Slave, Real

    N = {n}


    class Floor(Fmi2Slave):
        """Stores what it is given and returns a stored list: nothing but the wrapper's cost."""

        units = {{**{{f"x{{i}}": "1" for i in range(N)}}, **{{f"y{{i}}": "1" for i in range(N)}}}}
        output_dependencies = {{f"y{{i}}": [] for i in range(N)}}

        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            self.values = [0.0] * N
            for i in range(N):
                self.register_variable(Real(f"x{{i}}", causality=Fmi2Causality.input, start=0.0))
                self.register_variable(Real(f"y{{i}}", causality=Fmi2Causality.output))

        def get_real(self, vrs):
            return self.values

        def set_real(self, vrs, values):
            self.values = values

        def do_step(self, current_time, step_size):
            return True
''')


# The same with StatefulSlave's slot lists and guards around nothing: what the base class adds.
SLAVE_FLOOR_SOURCE = textwrap.dedent('''
    from pythonfmu import Fmi2Causality, Real

    from flexlambda.cosim.fmu.slave import StatefulSlave

    N = {n}


    class SlaveFloor(StatefulSlave):
        """Slot lists, guarded entry points, a step that does nothing."""

        units = {{**{{f"x{{i}}": "1" for i in range(N)}}, **{{f"y{{i}}": "1" for i in range(N)}}}}
        output_dependencies = {{f"y{{i}}": [] for i in range(N)}}

        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            self.inputs = [0.0] * N
            self.outputs = [0.0] * N
            self.register_real_slots("inputs", [Real(f"x{{i}}", causality=Fmi2Causality.input, start=0.0)
                                                for i in range(N)], writable=True)
            self.register_real_slots("outputs", [Real(f"y{{i}}", causality=Fmi2Causality.output)
                                                 for i in range(N)])

        def do_step(self, current_time, step_size):
            return True
''')


def per_call(function, calls: int, repeat: int) -> float:
    """Best microseconds per call over ``repeat`` blocks of ``calls`` calls."""
    best = float("inf")
    for _ in range(repeat):
        start = time.perf_counter()
        for _ in range(calls):
            function()
        best = min(best, (time.perf_counter() - start) / calls)
    return best * 1e6


def set_parameters(fmu: LocalFMU, values: dict) -> None:
    setters = {"Real": fmu.set_real, "Integer": fmu.set_integer, "Enumeration": fmu.set_integer,
               "Boolean": fmu.set_boolean, "String": fmu.set_string}
    for name, value in values.items():
        variable = fmu.variables[name]
        setters[variable.type]([variable.value_reference], [value])


def hosted(name: str, path: Path, parameters: dict) -> LocalFMU:
    fmu = LocalFMU(name, path)
    fmu.instantiate()
    fmu.setup_experiment(0.0)
    fmu.enter_initialization_mode()
    set_parameters(fmu, parameters)
    fmu.exit_initialization_mode()
    return fmu


def batches(fmu: LocalFMU) -> tuple[list[int], list[int]]:
    """(output, input) value references of the Reals, in the model description's order."""
    reals = [v for v in fmu.variables.values() if v.type == "Real"]
    return ([v.value_reference for v in reals if v.causality == "output"],
            [v.value_reference for v in reals if v.causality == "input"])


def measure(fmu: LocalFMU, calls: int, repeat: int, given: dict[str, float]) -> dict[str, float | int]:
    """Get, set and doStep figures; the inputs are set to ``given`` (by name) or left as they are,
    and one step is taken first, so the outputs are those of a step, as in the loop."""
    outputs, inputs = batches(fmu)
    figures: dict[str, float | int] = {"n_out": len(outputs), "n_in": len(inputs)}
    if inputs:
        write = fmu.real_writer(inputs)
        write.buffer[:] = fmu.get_real(inputs)
        names = {v.value_reference: v.name for v in fmu.variables.values()}
        for i, vr in enumerate(inputs):
            write.buffer[i] = given.get(names[vr], write.buffer[i])
        write(write.buffer)
    fmu.do_step(START - STEP, STEP)
    figures["get"] = per_call(fmu.real_reader(outputs), calls, repeat)
    if inputs:
        figures["set"] = per_call(lambda: write(write.buffer), calls, repeat)
    clock = [START]

    def step() -> None:
        fmu.do_step(clock[0], STEP)
        clock[0] += STEP
    figures["doStep"] = per_call(step, max(1, calls // 4), repeat)
    return figures


def library_step(component: str, parameters: dict, internal_step: float) -> Callable[[], object] | None:
    """The library call an adapter's doStep makes, with the inputs the bench gives the FMU."""
    if component == "plant":
        model = RobotModel(parameters)
        plant = Plant(model, equilibrium_state(model, parameters["x_ee_start"], parameters["y_ee_start"]),
                      internal_step)
        return lambda: plant.advance(STEP, (0.0, 0.0), (0.0, 0.0))
    if component == "friction":
        lugre, v = LuGre(LuGreParameters.from_mapping(parameters)), list(FRICTION_VELOCITIES.values())
        return lambda: lugre.step(v, STEP)
    if component == "load":
        load, clock = EEForceParameters.from_mapping(parameters), [START]

        def average():
            clock[0] += STEP
            return ee_force_average(clock[0] - STEP, STEP, load)
        return average
    return None  # the controller's doStep is the control law's


def floor_figures(folder: Path, sizes: set[int], calls: int, repeat: int,
                  template: str = FLOOR_SOURCE, name: str = "Floor") -> dict[int, dict]:
    figures = {}
    for n in sorted(sizes):
        source = folder / f"{name}{n}" / f"{name}.py"
        source.parent.mkdir()
        source.write_text(template.format(n=n))
        fmu = hosted(f"{name}{n}", build_fmu(source, source.parent), {})
        try:
            figures[n] = measure(fmu, calls, repeat, {})
        finally:
            fmu.terminate()
            fmu.free()
    return figures


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=4000)
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    parameters = component_parameters(SCENARIO, CONTROLLER)
    with tempfile.TemporaryDirectory(prefix="bench_fmu_calls_") as tmp:
        built = build_all(Path(tmp) / "fmus")
        results, library, plant_outputs = {}, {}, {}
        for component in ("plant", "friction", "load", "controller"):
            fmu = hosted(component, built[component], parameters[component])
            try:
                if component == "plant":  # the controller measures the robot at rest, where it starts
                    outputs = batches(fmu)[0]
                    names = {v.value_reference: v.name for v in fmu.variables.values()}
                    plant_outputs = dict(zip((names[vr] for vr in outputs), fmu.get_real(outputs)))
                    internal_step = fmu.get_real([fmu.variables["internal_step"].value_reference])[0]
                given = {"controller": plant_outputs, "friction": FRICTION_VELOCITIES}.get(component, {})
                results[component] = measure(fmu, args.calls, args.repeat, given)
            finally:
                fmu.terminate()
                fmu.free()
            call = library_step(component, parameters[component], internal_step)
            if call is not None:
                library[component] = per_call(call, max(1, args.calls // 4), args.repeat)
        sizes = {r["n_out"] for r in results.values()} | {r["n_in"] for r in results.values() if r["n_in"]}
        floor = floor_figures(Path(tmp), sizes, args.calls, args.repeat)
        slave_floor = floor_figures(Path(tmp), sizes, args.calls, args.repeat, SLAVE_FLOOR_SOURCE, "SlaveFloor")

    print(f"us per call through pythonfmu's C wrapper (best of {args.repeat} x {args.calls} calls; "
          f"doStep of {STEP * 1e3:g} ms; python = ours - floor of the same batch size)")
    print(f"{'FMU':11s} {'get (n)':>14s} {'python':>7s} {'set (n)':>14s} {'python':>7s} "
          f"{'doStep':>8s} {'python':>7s} {'library':>8s} {'adapter':>8s}")
    for component, r in results.items():
        get_floor = floor[r["n_out"]]["get"]
        row = f"{component:11s} {r['get']:8.2f} ({r['n_out']:2d}) {r['get'] - get_floor:7.2f}"
        if r["n_in"]:
            set_floor = floor[r["n_in"]]["set"]
            row += f" {r['set']:8.2f} ({r['n_in']:2d}) {r['set'] - set_floor:7.2f}"
        else:
            row += f" {'-':>14s} {'-':>7s}"
        step_floor = floor[r["n_out"]]["doStep"]
        row += f" {r['doStep']:8.2f} {r['doStep'] - step_floor:7.2f}"
        if component in library:
            row += f" {library[component]:8.2f} {r['doStep'] - step_floor - library[component]:8.2f}"
        print(row)
    for n, r in floor.items():
        print(f"{'floor':11s} {r['get']:8.2f} ({n:2d}) {'':7s} {r['set']:8.2f} ({n:2d}) {'':7s} {r['doStep']:8.2f}")
    for n, r in slave_floor.items():
        f = floor[n]
        print(f"{'slave floor':11s} {r['get']:8.2f} ({n:2d}) {r['get'] - f['get']:7.2f} {r['set']:8.2f} ({n:2d}) "
              f"{r['set'] - f['set']:7.2f} {r['doStep']:8.2f} {r['doStep'] - f['doStep']:7.2f}")
    print("doStep: python = ours - floor; library = the call the adapter makes (Plant.advance, LuGre.step,")
    print("ee_force_average) timed alone in this process; adapter = python - library (the controller's is")
    print("its control law)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
