"""``flexlambda bound``: the physical limit of the EE force step (study/performance_bound.py).

Prints, per drive limit, the least peak e_abs any controller can reach for
the ``ee_force`` step, the Euclidean peak the LP's own input reaches on the
linearized plant and on the nonlinear one, and the least peak of a
controller that reacts only once the sensors tell the step at ``--confidence``;
with ``--controllers``, every controller's ``ee_force`` result (ideal and
sensors, monolithic reference) as a multiple of both bounds at the
controllers' own drive limit.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from ...cosim.errors import UserError
from ..control.controllers import KINDS
from .performance_bound import (DIRECTIONS, WINDOW, detection, ee_force_step, limited, minimum_peak, replay,
                                sensing_limited)
from .reference import run_reference
from .system import component_parameters

SCENARIO = "ee_force"


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--limits", type=float, nargs="+", default=[50.0, 100.0, 150.0, 300.0],
                        help="drive force limits [N] (default: 50 100 150 300)")
    parser.add_argument("--window", type=float, default=WINDOW, help="the error's window after the onset [s]")
    parser.add_argument("--directions", type=int, default=DIRECTIONS,
                        help="sides of the polygon under the Euclidean norm")
    parser.add_argument("--confidence", type=float, default=0.95,
                        help="the sensing bound's: a test that tells the step errs with 1 - this either way "
                             "(default 0.95)")
    parser.add_argument("--controllers", nargs="*", metavar="C",
                        help=f"also these controllers' {SCENARIO} results (none given: {', '.join(KINDS)})")
    parser.add_argument("--param", action="append", default=[], metavar="COMPONENT.VARIABLE=VALUE",
                        help="override a parameter (repeatable)")
    parser.add_argument("--json", type=Path, help="write the figures to this file too")


def run(args) -> int:
    params = component_parameters(SCENARIO, None, args.param)
    problem = ee_force_step(params, window=args.window)
    seen = detection(problem, params["plant"], args.confidence)
    shown = min(len(seen.evidence) - 1, max(10, (seen.first or 0) + 2))
    print(f"d' of the step after 1..{shown} readings: " + ", ".join(f"{d:.2f}" for d in seen.evidence[1:shown + 1]))
    if seen.first is None:
        raise UserError(f"the sensors do not tell the step (d' >= {seen.threshold:.2f}) within the window")
    print(f"the step is told at {args.confidence:g} confidence (d' >= {seen.threshold:.2f}) after "
          f"{seen.first} readings ({seen.first * problem.h * 1e3:g} ms): the input reacts from then on\n")
    rows = []
    print("| drive limit [N] | bound, full information [mm] | LP input, linear [mm] | LP input, nonlinear plant [mm] "
          "| bound on the sensors [mm] |")
    print("|---|---|---|---|---|")
    for u_max in args.limits:
        found = minimum_peak(limited(problem, u_max), directions=args.directions, error_scale=1e-3)
        nonlinear = replay(problem, found.u)
        sensed = minimum_peak(sensing_limited(limited(problem, u_max), seen.first), directions=args.directions,
                              error_scale=1e-3)
        rows.append({"u_max": u_max, "bound": found.bound, "lp_peak": found.peak, "nonlinear_peak": nonlinear,
                     "sensing_bound": sensed.bound})
        print(f"| {u_max:g} | {found.bound * 1e3:.3f} | {found.peak * 1e3:.3f} | {nonlinear * 1e3:.3f} "
              f"| {sensed.bound * 1e3:.3f} |", flush=True)
    figures = {"scenario": SCENARIO, "window_s": args.window, "directions": args.directions,
               "confidence": args.confidence, "evidence": seen.evidence.tolist(), "threshold": seen.threshold,
               "first_reacting_sample": seen.first, "limits": rows}
    if args.controllers is not None:
        figures["controllers"] = _controllers(args, rows, problem, seen.first)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(figures, indent=1))
    return 0


def _controllers(args, rows, problem, first) -> list[dict]:
    found = []
    kinds = args.controllers or list(KINDS)
    print("\n| controller | measurement | max e-abs [mm] | peak force [N] | multiple of the bound "
          "| multiple of the sensing bound |")
    print("|---|---|---|---|---|---|")
    for kind in kinds:
        for measurement in ("ideal", "sensors"):
            params = component_parameters(SCENARIO, kind, [*args.param, f"controller.measurement={measurement}"])
            u_max = float(params["controller"]["u_max"])
            row = next((r for r in rows if r["u_max"] == u_max), None)
            if row is None:
                system = limited(problem, u_max)
                row = {key: minimum_peak(s, directions=args.directions, error_scale=1e-3).bound
                       for key, s in (("bound", system), ("sensing_bound", sensing_limited(system, first)))}
            bound, sensing = row["bound"], row["sensing_bound"]
            try:
                s = run_reference(params, scenario=SCENARIO, lyapunov=False).summary
            except UserError as exc:
                print(f"| {kind} | {measurement} | {exc} | | |", flush=True)
                continue
            found.append({"controller": kind, "measurement": measurement, "e_abs_max": s["e_abs_max"],
                          "u_peak": s["u_peak"], "u_max": u_max, "multiple": s["e_abs_max"] / bound,
                          "sensing_multiple": s["e_abs_max"] / sensing})
            print(f"| {kind} | {measurement} | {s['e_abs_max'] * 1e3:.3f} | {s['u_peak']:.1f} | "
                  f"{s['e_abs_max'] / bound:.2f} | {s['e_abs_max'] / sensing:.2f} |", flush=True)
    return found
