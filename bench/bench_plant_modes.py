"""Every scenario x controller on the sensors with a plant of 1, 2 and 3 elastic modes.

    python bench/bench_plant_modes.py [--modes 1 2 3] [--controllers ff fl ...] [--param C.V=X ...]
    python bench/bench_plant_modes.py --loop [--modes 1 2 3] [--param C.V=X ...]
    python bench/bench_plant_modes.py --shipped-gains ...   # the rest gains = the shipped: no schedule

The monolithic reference (study/reference.py, the co-simulation's experiment)
with ``controller.measurement=sensors`` and ``plant.n_modes=N``: the
controller keeps its one-mode model, the plant its own N. One row per run:
max e-abs [mm], peak drive force [N] and time at the drive limit [ms] over
the default 0.9 s, or where the closed loop left the workspace; the last
column is the verdict of study/stability.py against the one-mode run
(the first of ``--modes``). docs/results.md ("A plant of more modes")
quotes this table.

``--loop`` prints instead the linearized sampled loop of nlc on the sensors
(study/spillover.py) at rest at poses along the path, with the shipped gains
and with the gains the sensors' schedule takes there: per plant the least
damped pole (its rate [1/s] and frequency [Hz]), with 1 mode that of the
poles above 25 Hz (the law's stiff cart pair) and with 3 modes that of the
poles above 38 Hz (the third mode's).
"""
from __future__ import annotations

import argparse

import flexlambda  # noqa: F401  first: it sets one BLAS thread before numpy loads, as the command line runs

import numpy as np  # noqa: E402

from flexlambda.cosim.errors import UserError  # noqa: E402
from flexlambda.robot.control.kinds import KINDS  # noqa: E402
from flexlambda.robot.parameters import load_parameter_set  # noqa: E402
from flexlambda.robot.study.reference import run_reference  # noqa: E402
from flexlambda.robot.study.spillover import continuous_poles, least_damped, sampled_loop  # noqa: E402
from flexlambda.robot.study.stability import instability  # noqa: E402
from flexlambda.robot.control.controllers import build_controller, path_position  # noqa: E402
from flexlambda.robot.study.system import SCENARIOS, component_parameters  # noqa: E402


def one_run(scenario: str, controller: str, n_modes: int, extra=()) -> dict | str:
    """The run's summary.json, or why it failed."""
    params = ["controller.measurement=sensors", f"plant.n_modes={n_modes}", *extra]
    try:
        return run_reference(component_parameters(scenario, controller, params), scenario=scenario,
                             lyapunov=False).summary
    except UserError as exc:
        return f"diverges ({exc})"


def cell(run: dict | str) -> str:
    if isinstance(run, str):
        return run
    return f"{run['e_abs_max'] * 1e3:.3f} mm, {run['u_peak']:.1f} N, {run['time_at_limit_s'] * 1e3:.0f} ms"


def verdict(runs: list) -> str:
    first, others = runs[0], runs[1:]
    if isinstance(first, str):
        return "no one-mode run"
    reasons = ["diverges" if isinstance(r, str) else instability(r, first) for r in others]
    return "; ".join(r for r in reasons if r) or "stable"


def pole(p: complex) -> str:
    return f"{p.real:+.1f} /s, {p.imag / (2 * np.pi):.1f} Hz"


def loop_table(modes, extra) -> None:
    """The least damped poles of nlc's sampled loop along the path (study/spillover.py)."""
    plants = {n: component_parameters("undisturbed", "nlc", ["controller.measurement=sensors", f"plant.n_modes={n}",
                                                             *extra]) for n in modes}
    ctrl = build_controller(plants[modes[0]]["controller"])
    path = ctrl.traj.parameters
    start, end = np.array([path.x_start, path.y_start]), np.array([path.x_end, path.y_end])
    print("| path position | EE [m] | gains | " + " | ".join(f"{n} mode{'s' * (n > 1)}" for n in modes)
          + " | 1 mode, above 25 Hz | 3 modes, above 38 Hz |")
    print("|---|---|---|" + "---|" * (len(modes) + 2))
    for along in (0.0, 0.25, 0.5, 0.75, 0.85, 0.9, 0.95, 0.99, 0.995, 1.0):
        pose = start + along * (end - start)
        for name, gains in (("shipped", ctrl.blended_gains(0.0)), ("sensors", ctrl.gains_along(along))):
            cells, bands = [], {}
            for n in modes:
                poles = continuous_poles(sampled_loop(plants[n]["plant"], ctrl, pose, gains), ctrl.h)
                cells.append(pole(least_damped(poles)))
                bands[n] = pole(least_damped(poles, (25.0, np.inf) if n == 1 else (38.0, np.inf)))
            print(f"| {along:g} | ({pose[0]:.3f}, {pose[1]:.3f}) | {name} | " + " | ".join(cells)
                  + f" | {bands.get(1, '-')} | {bands.get(3, '-')} |", flush=True)
    if 3 in modes:
        growth, t = 0.0, path.t_m
        while t < path.t_m + path.T:  # the poses the motion passes, each frozen for 2 ms
            along = float(path_position(ctrl.traj.evaluate(t)[0], path))
            poles = continuous_poles(sampled_loop(plants[3]["plant"], ctrl, start + along * (end - start),
                                                 ctrl.gains_along(along)), ctrl.h)
            growth += max(least_damped(poles).real, 0.0) * 2e-3
            t += 2e-3
        print(f"\nOver the motion with 3 modes, the sensors' gains: the frozen poses' growth rates integrate "
              f"to {growth:.2f} (a factor {np.exp(growth):.2f}); at rest the least damped pole decays.")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--modes", type=int, nargs="+", default=[1, 2, 3])
    parser.add_argument("--controllers", nargs="+", default=list(KINDS))
    parser.add_argument("--scenarios", nargs="+", default=list(SCENARIOS))
    parser.add_argument("--param", action="append", default=[], metavar="COMPONENT.VARIABLE=VALUE",
                        help="a further override of every run (repeatable)")
    parser.add_argument("--loop", action="store_true", help="the linearized sampled loop's poles instead")
    parser.add_argument("--shipped-gains", action="store_true",
                        help="the rest gains set to the shipped K_P, K_D: the sensors' runs without the schedule")
    args = parser.parse_args()
    if args.shipped_gains:
        gains = load_parameter_set("gains")
        args.param += [f"controller.{name[:2]}R{name[2:]}={gains[name]!r}" for name in gains
                       if name.startswith(("KP_", "KD_"))]
    if args.loop:
        loop_table(args.modes, args.param)
        return
    print("| scenario | controller | " + " | ".join(f"{n} mode{'s' * (n > 1)}" for n in args.modes)
          + " | verdict |")
    print("|---|---|" + "---|" * (len(args.modes) + 1))
    for scenario in args.scenarios:
        for controller in args.controllers:
            runs = [one_run(scenario, controller, n, args.param) for n in args.modes]
            print(f"| {scenario} | {controller} | " + " | ".join(map(cell, runs)) + f" | {verdict(runs)} |",
                  flush=True)


if __name__ == "__main__":
    main()
