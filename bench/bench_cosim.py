"""Speed of the robot co-simulation at 1 ms, side by side in one run: our master, the monolithic
reference and libcosim on the same .ssp, against the targets (real-time factor >= 10, co-simulation /
monolithic <= 1.5, share outside doStep <= 25 %, ours / libcosim <= 0.6), with the profile of where the time goes.

    python bench/bench_cosim.py [--ssp build/LambdaRobot.ssp] [--repeat 5] [--cases undisturbed,combined]

Without --ssp the four FMUs and the archive are built into a temporary folder
first, so the figures are those of the current sources. Every figure is the
best of --repeat runs (the machine is shared; the best run is the one least
disturbed). For each task with nlc-dob, Gauss-Seidel:

- which step loop ran (the compiled one unless it could not) and the Python
  loop's time per step on the same run, for comparison;
- real-time factor of the loop (steps only), and of the whole run (reading
  the .ssp, loading, instantiating and initializing the FMUs, the loop,
  freeing them);
- co-simulation / monolithic wall time: loop over the reference's loop (its
  wall time minus the set-up it reports), and
  whole run over whole run; the reference is timed with and without its
  Lyapunov probe (a diagnostic column; without it every other column is
  unchanged, which is checked);
- share of the loop's wall time spent outside the FMUs' doStep (of the fastest
  loop, as every figure here; and its range over the runs, since a run whose
  doSteps happened to be fast shows a higher share);
- our wall time over libcosim's (libcosimpy, in a child process): per step
  (libcosim's steps after the first, our loop) and for the whole run.

The profile: per FMU and step the doStep, get and set times the master
measured, the master's own share, and inside the FMUs (their Python classes
run in this process without pythonfmu's C wrapper) what the controller's
doStep spends in the control law (``update``) and the desired-path output
(``desired``), and the plant's in its integrator (``advance``).
"""
from __future__ import annotations

import argparse
import importlib
import json
import os
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "robot" / "fmus"))

from libcosim_child import run_libcosim  # noqa: E402

from flexlambda.robot.study.cosim_profile import robot_cosimulate  # noqa: E402
from flexlambda.robot.parameters import project_ssp_dir, read_ssv  # noqa: E402
from flexlambda.cosim.ssp import read_system  # noqa: E402
from flexlambda.robot.study.reference import run_reference  # noqa: E402
from flexlambda.robot.study.system import component_parameters  # noqa: E402

CONTROLLER = "nlc-dob"
STEP, STOP = 1e-3, 0.9
TARGETS = {"rtf": 10.0, "monolithic": 1.5, "outside": 0.25, "libcosim": 0.6}


def best(runs, key):
    return min(runs, key=key)


# -- our master ------------------------------------------------------------------------

def ours(ssp: Path, scenario: str, repeat: int, native: bool = True) -> dict:
    """Our master; ``native=False`` forces the Python step loop (FLEXLAMBDA_NATIVE_LOOP=0)."""
    before = os.environ.get("FLEXLAMBDA_NATIVE_LOOP")
    os.environ["FLEXLAMBDA_NATIVE_LOOP"] = "1" if native else "0"
    try:
        runs = [robot_cosimulate(ssp, scenario=scenario, controller=CONTROLLER, step=STEP, stop=STOP,
                                 algorithm="gauss-seidel").summary for _ in range(repeat)]
    finally:
        if before is None:
            del os.environ["FLEXLAMBDA_NATIVE_LOOP"]
        else:
            os.environ["FLEXLAMBDA_NATIVE_LOOP"] = before
    fastest_loop = best(runs, lambda s: s["loop_wall_time_s"])
    return {"loop_s": fastest_loop["loop_wall_time_s"], "wall_s": min(s["wall_time_s"] for s in runs),
            "steps": fastest_loop["steps"], "timing": fastest_loop["timing"], "loop": fastest_loop["loop"],
            "shares": [1 - sum(t["doStep_s"] for t in s["timing"].values()) / s["loop_wall_time_s"] for s in runs]}


# -- the monolithic reference ----------------------------------------------------------

def reference(scenario: str, repeat: int, probe: bool) -> dict:
    params = component_parameters(scenario, CONTROLLER)
    runs = [run_reference(params, step=STEP, stop=STOP, scenario=scenario, lyapunov=probe) for _ in range(repeat)]
    fastest = min(runs, key=lambda r: r.summary["wall_time_s"] - r.summary["setup_time_s"])
    s = fastest.summary
    return {"wall_s": s["wall_time_s"], "loop_s": s["wall_time_s"] - s["setup_time_s"], "columns": fastest.columns}


def same_columns(a: dict, b: dict) -> bool:
    return all(np.array_equal(a[name], b[name]) for name in a if name != "lyapunov")


# -- libcosim ------------------------------------------------------------------------------

def libcosim(ssp: Path, scenario: str, repeat: int) -> dict:
    # libcosim reads no system-level binding: the scenario goes in as initial values
    initial = dict(read_ssv(project_ssp_dir() / f"scenario_{scenario}.ssv"))
    initial["controller.controller"] = CONTROLLER
    runs = []
    for _ in range(repeat):
        run = run_libcosim(ssp, step=STEP, stop=STOP, initial=initial)
        if run.returncode != 0 or not run.ok:
            raise SystemExit(f"libcosim failed (exit status {run.returncode}): {run.stderr[-1000:]}")
        runs.append(run)
    return {"per_step_s": min(r.rest_s / (r.steps - 1) for r in runs),
            "wall_s": min(r.load_s + r.first_step_s + r.rest_s for r in runs),
            "load_s": min(r.load_s for r in runs)}


# -- inside the FMUs -----------------------------------------------------------------------

def _slaves(ssp: Path, scenario: str, folder: Path) -> tuple[dict, dict]:
    """The four FMUs' slave objects from their own resources, set up like the master sets them."""
    spec = read_system(ssp)
    slaves = {}
    for name, component in spec.components.items():
        target = folder / name
        zipfile.ZipFile(component.source).extractall(target)
        resources = target / "resources"
        sys.path.insert(0, str(resources))
        module = importlib.import_module((resources / "slavemodule.txt").read_text().strip())
        model_identifier = Path(component.source).stem
        slaves[name] = getattr(module, model_identifier)(instance_name=name, resources=str(resources))
    spec.close()
    overrides = dict(read_ssv(project_ssp_dir() / f"scenario_{scenario}.ssv"))
    overrides["controller.controller"] = CONTROLLER
    for full, value in overrides.items():
        component, _, variable = full.partition(".")
        slave = slaves[component]
        vr = next(k for k, v in slave.vars.items() if v.name == variable)
        setter = {bool: slave.set_boolean, str: slave.set_string, float: slave.set_real}[type(value)]
        setter([vr], [value])
    return slaves, {c.end_element + "." + c.end_connector: (c.start_element, c.start_connector)
                    for c in spec.connections}


def in_fmu_profile(ssp: Path, scenario: str, repeat: int) -> dict[str, float]:
    """Microseconds per step inside the FMUs' Python code, each figure the best of ``repeat`` child processes.

    A child imports the FMUs' bundled modules itself; in this process they
    would shadow the ones the FMUs import when the next co-simulation loads them.
    """
    runs = []
    for _ in range(repeat):
        result = subprocess.run([sys.executable, __file__, "--inside", str(ssp), scenario], capture_output=True,
                                text=True, timeout=600)
        if result.returncode != 0:
            raise SystemExit(f"the in-FMU profile failed: {result.stderr[-2000:]}")
        runs.append(json.loads(result.stdout.strip().splitlines()[-1]))
    return {key: min(run[key] for run in runs) for key in runs[0]}


def _in_fmu_profile_here(ssp: Path, scenario: str) -> dict[str, float]:
    """One Gauss-Seidel run over the FMUs' slave objects in this process, timed piece by piece."""
    with tempfile.TemporaryDirectory(prefix="bench_cosim_") as tmp:
        slaves, sources = _slaves(ssp, scenario, Path(tmp))
        order = ["load", "controller", "friction", "plant"]
        for slave in slaves.values():
            slave.setup_experiment(0.0)
            slave.enter_initialization_mode()
        for slave in slaves.values():
            slave.exit_initialization_mode()
        outputs = {n: [k for k, v in s.vars.items() if v.causality.name == "output"] for n, s in slaves.items()}
        inputs = {n: [k for k, v in s.vars.items() if v.causality.name == "input"] for n, s in slaves.items()}
        values = {n: dict(zip((s.vars[k].name for k in outputs[n]), s.get_real(outputs[n])))
                  for n, s in slaves.items()}
        spent = {key: 0.0 for key in ("controller.update", "controller.desired", "plant.advance")}
        ctrl = slaves["controller"]._controller
        plant = slaves["plant"]._plant
        perf = time.perf_counter

        def timed(owner, attribute, key):
            inner = getattr(owner, attribute)

            def call(*args):
                t0 = perf()
                try:
                    return inner(*args)
                finally:
                    spent[key] += perf() - t0
            setattr(owner, attribute, call)
        timed(ctrl, "update", "controller.update")
        timed(ctrl, "desired", "controller.desired")
        timed(plant, "advance", "plant.advance")
        for name in order:
            spent.update({f"{name}.doStep": 0.0, f"{name}.get": 0.0, f"{name}.set": 0.0})
        steps = round(STOP / STEP)
        for n in range(steps):
            for name in order:
                slave = slaves[name]
                if inputs[name]:
                    feed = [values[src][out] for src, out in
                            (sources[f"{name}.{slave.vars[k].name}"] for k in inputs[name])]
                    t0 = perf()
                    slave.set_real(inputs[name], feed)
                    spent[f"{name}.set"] += perf() - t0
                t0 = perf()
                slave.do_step(n * STEP, STEP)
                t1 = perf()
                got = slave.get_real(outputs[name])
                spent[f"{name}.get"] += perf() - t1
                spent[f"{name}.doStep"] += t1 - t0
                values[name] = dict(zip((slave.vars[k].name for k in outputs[name]), got))
    return {key: value / steps * 1e6 for key, value in spent.items()}


# -- report --------------------------------------------------------------------------------

def verdict(value: float, target: float, larger_is_better: bool) -> str:
    met = value >= target if larger_is_better else value <= target
    return f"(target {'>=' if larger_is_better else '<='} {target:g}: {'met' if met else 'MISSED'})"


def report(scenario: str, ssp: Path, repeat: int) -> None:
    print(f"\n== {scenario} x {CONTROLLER}, {STEP * 1e3:g} ms, {STOP:g} s, Gauss-Seidel, best of {repeat} ==")
    co = ours(ssp, scenario, repeat)
    python_loop = ours(ssp, scenario, repeat, native=False)
    mono = reference(scenario, repeat, probe=True)
    bare = reference(scenario, repeat, probe=False)
    lc = libcosim(ssp, scenario, max(1, min(repeat, 3)))
    steps = co["steps"]
    loop, wall = co["loop_s"], co["wall_s"]
    do_step = sum(t["doStep_s"] for t in co["timing"].values())
    exchange = sum(t["get_s"] + t["set_s"] for t in co["timing"].values())
    outside = 1 - do_step / loop
    print(f"real-time factor, loop only          {STOP / loop:7.2f} {verdict(STOP / loop, TARGETS['rtf'], True)}"
          f"   loop {loop * 1e3:.1f} ms, {loop / steps * 1e6:.1f} us/step")
    print(f"step loop                            {co['loop']:>7s}   the Python loop on the same run: "
          f"{python_loop['loop_s'] / steps * 1e6:.1f} us/step (compiled / Python {loop / python_loop['loop_s']:.2f})")
    print(f"real-time factor, FMU loading too    {STOP / wall:7.2f}   whole run {wall * 1e3:.0f} ms "
          f"(loading, instantiation, initialization {(wall - loop) * 1e3:.0f} ms)")
    print(f"co-simulation / monolithic, loops    {loop / bare['loop_s']:7.2f} "
          f"{verdict(loop / bare['loop_s'], TARGETS['monolithic'], False)}   reference loop "
          f"{bare['loop_s'] * 1e3:.1f} ms without the Lyapunov probe ({mono['loop_s'] * 1e3:.1f} ms with it: "
          f"ratio {loop / mono['loop_s']:.2f})")
    print(f"co-simulation / monolithic, runs     {wall / bare['wall_s']:7.2f}   reference run "
          f"{bare['wall_s'] * 1e3:.1f} ms without the probe ({mono['wall_s'] * 1e3:.1f} ms with it); "
          f"the probe changes no other column: {same_columns(bare['columns'], mono['columns'])}")
    print(f"share of the loop outside doStep     {outside * 100:6.1f} % "
          f"{verdict(outside * 100, TARGETS['outside'] * 100, False)}   get/set {exchange / loop * 100:.1f} %, "
          f"master {(loop - do_step - exchange) / loop * 100:.1f} %; each of the {len(co['shares'])} runs "
          f"{min(co['shares']) * 100:.1f}-{max(co['shares']) * 100:.1f} %")
    print(f"ours / libcosim, per step            {loop / steps / lc['per_step_s']:7.2f} "
          f"{verdict(loop / steps / lc['per_step_s'], TARGETS['libcosim'], False)}   "
          f"{loop / steps * 1e6:.1f} vs {lc['per_step_s'] * 1e6:.1f} us/step")
    print(f"ours / libcosim, whole run           {wall / lc['wall_s']:7.2f}   {wall * 1e3:.0f} vs "
          f"{lc['wall_s'] * 1e3:.0f} ms (libcosim loading {lc['load_s'] * 1e3:.0f} ms)")
    print("profile, us per step (master's timing: doStep / get / set, each through pythonfmu's C wrapper):")
    for name, t in co["timing"].items():
        print(f"  {name:11s} {t['doStep_s'] / steps * 1e6:7.1f} {t['get_s'] / steps * 1e6:7.1f} "
              f"{t['set_s'] / steps * 1e6:7.1f}")
    print(f"  {'master':11s} {(loop - do_step - exchange) / steps * 1e6:7.1f}   (loop, recording, timing)")
    inside = in_fmu_profile(ssp, scenario, max(1, min(repeat, 3)))
    print("inside the FMUs, us per step (their Python code alone, no C wrapper; each figure its best of 3):")
    for name in ("load", "controller", "friction", "plant"):
        print(f"  {name:11s} doStep {inside[name + '.doStep']:6.1f}  get {inside[name + '.get']:5.1f}  "
              f"set {inside[name + '.set']:5.1f}")
    ctrl = inside["controller.doStep"]
    print(f"  controller doStep = update {inside['controller.update']:.1f} + desired "
          f"{inside['controller.desired']:.1f} + adapter {ctrl - inside['controller.update'] - inside['controller.desired']:.1f}")
    print(f"  plant doStep = advance {inside['plant.advance']:.1f} + adapter "
          f"{inside['plant.doStep'] - inside['plant.advance']:.1f}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ssp", help="a built LambdaRobot.ssp (default: build one from the sources)")
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--cases", default="undisturbed,combined")
    parser.add_argument("--inside", nargs=2, metavar=("SSP", "SCENARIO"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.inside:
        print(json.dumps(_in_fmu_profile_here(Path(args.inside[0]), args.inside[1])))
        return 0
    with tempfile.TemporaryDirectory(prefix="bench_cosim_build_") as tmp:
        if args.ssp:
            ssp = Path(args.ssp).resolve()
        else:
            from flexlambda.robot.fmus.build_command import build_all

            build_all(tmp)
            ssp = Path(tmp) / "LambdaRobot.ssp"
        for scenario in args.cases.split(","):
            report(scenario.strip(), ssp, args.repeat)
    return 0


if __name__ == "__main__":
    sys.exit(main())
