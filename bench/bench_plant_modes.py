"""Every scenario x controller on the sensors with a plant of 1, 2 and 3 elastic modes.

    python bench/bench_plant_modes.py [--modes 1 2 3] [--controllers fl nlc nlc-dob nlc-mdob] [--param C.V=X ...]

The monolithic reference (study/reference.py, the co-simulation's experiment)
with ``controller.measurement=sensors`` and ``plant.n_modes=N``: the
controller keeps its one-mode model, the plant its own N. One row per run:
max e-abs [mm] and peak drive force [N] over the default 0.9 s, or where the
closed loop left the workspace. docs/results.md ("A plant of more modes")
quotes this table.
"""
from __future__ import annotations

import argparse

from flexlambda.cosim.errors import UserError
from flexlambda.robot.study.reference import run_reference
from flexlambda.robot.study.system import SCENARIOS, component_parameters


def one_run(scenario: str, controller: str, n_modes: int, extra=()) -> str:
    params = ["controller.measurement=sensors", f"plant.n_modes={n_modes}", *extra]
    try:
        s = run_reference(component_parameters(scenario, controller, params), scenario=scenario,
                          lyapunov=False).summary
    except UserError as exc:
        return f"diverges ({exc})"
    return f"{s['e_abs_max'] * 1e3:.3f} mm, {s['u_peak']:.1f} N"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--modes", type=int, nargs="+", default=[1, 2, 3])
    parser.add_argument("--controllers", nargs="+", default=["fl", "nlc", "nlc-dob", "nlc-mdob"])
    parser.add_argument("--scenarios", nargs="+", default=list(SCENARIOS))
    parser.add_argument("--param", action="append", default=[], metavar="COMPONENT.VARIABLE=VALUE",
                        help="a further override of every run (repeatable)")
    args = parser.parse_args()
    print("| scenario | controller | " + " | ".join(f"{n} mode{'s' * (n > 1)}" for n in args.modes) + " |")
    print("|---|---|" + "---|" * len(args.modes))
    for scenario in args.scenarios:
        for controller in args.controllers:
            cells = [one_run(scenario, controller, n, args.param) for n in args.modes]
            print(f"| {scenario} | {controller} | " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
