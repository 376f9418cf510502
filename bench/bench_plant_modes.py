"""Every scenario x controller on the sensors with a plant of 1, 2 and 3 elastic modes.

    python bench/bench_plant_modes.py [--modes 1 2 3] [--controllers ff fl ...] [--param C.V=X ...]

The monolithic reference (study/reference.py, the co-simulation's experiment)
with ``controller.measurement=sensors`` and ``plant.n_modes=N``: the
controller keeps its one-mode model, the plant its own N. One row per run:
max e-abs [mm], peak drive force [N] and time at the drive limit [ms] over
the default 0.9 s, or where the closed loop left the workspace; the last
column is the verdict of study/stability.py against the one-mode run
(the first of ``--modes``). docs/results.md ("A plant of more modes")
quotes this table.
"""
from __future__ import annotations

import argparse
import os

from flexlambda import blas_environment

os.environ.update(blas_environment())  # before numpy loads: the BLAS rounding of the command line and the study

from flexlambda.cosim.errors import UserError  # noqa: E402
from flexlambda.robot.control.kinds import KINDS  # noqa: E402
from flexlambda.robot.study.reference import run_reference  # noqa: E402
from flexlambda.robot.study.stability import instability  # noqa: E402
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--modes", type=int, nargs="+", default=[1, 2, 3])
    parser.add_argument("--controllers", nargs="+", default=list(KINDS))
    parser.add_argument("--scenarios", nargs="+", default=list(SCENARIOS))
    parser.add_argument("--param", action="append", default=[], metavar="COMPONENT.VARIABLE=VALUE",
                        help="a further override of every run (repeatable)")
    args = parser.parse_args()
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
