"""``flexlambda paper``: the paper's study, every scenario x controller co-simulated
next to its monolithic reference, the figures of the paper's Fig. 6-13, the
summary table and the claims."""
from __future__ import annotations

import argparse
from pathlib import Path

from .study import CONTROLLERS, MEASUREMENTS, run_study
from .system import SCENARIOS


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, default=Path("out/paper"), help="output folder (default out/paper)")
    parser.add_argument("--reference-only", action="store_true",
                        help="run the monolithic references only (no FMUs, no co-simulation)")
    parser.add_argument("--workers", type=int, default=2,
                        help="worker processes for the runs and the figures (default 2)")
    parser.add_argument("--ssp", type=Path, default=None,
                        help="co-simulate this system (default: the project's, built from its sources into "
                             "the cache on first use)")
    parser.add_argument("--scenario", action="append", choices=SCENARIOS, default=None,
                        help="limit the study to these scenarios (repeatable; default all)")
    parser.add_argument("--controller", action="append", choices=CONTROLLERS, default=None,
                        help="limit the study to these controllers (repeatable; default all)")
    parser.add_argument("--measurement", choices=("both", "ideal"), default="both",
                        help="both: the grid with the exact state (the paper's, the claims') and again on the "
                             "sensors through the estimator (default); ideal: the first only")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args) -> int:
    from .claims import evaluate
    from .figures import write_figures
    from .table import SENSOR_FIELDS, claims_console, cosim_banner, markdown_table, summary_rows, write_tables

    scenarios = tuple(args.scenario or SCENARIOS)
    controllers = tuple(args.controller or CONTROLLERS)
    study = run_study(args.out, scenarios, controllers, reference_only=args.reference_only,
                      workers=args.workers, ssp=args.ssp, progress=not args.no_progress,
                      measurements=MEASUREMENTS if args.measurement == "both" else ("ideal",))
    claims = evaluate(study.outcomes, scenarios, "reference")
    cosim_claims = evaluate(study.outcomes, scenarios, "cosim") if study.cosimulated else None
    figures = write_figures(study, args.out / "figures", workers=args.workers)
    paths = write_tables(study, claims, cosim_claims, args.out)

    print(cosim_banner(study).replace("**", ""))
    print(markdown_table(summary_rows(study.grid)))
    if study.sensor_runs:
        print("on the sensors (measurement = sensors):")
        print(markdown_table(summary_rows(study.sensor_runs, "sensors"), SENSOR_FIELDS))
    print(claims_console(claims))
    if cosim_claims:
        differ = [c.title for c, r in zip(cosim_claims, claims) if c.verdict != r.verdict]
        print("co-simulation runs: " + ("same verdicts" if not differ else "DIFFERENT verdict for: "
                                        + "; ".join(differ)))
    print(f"\n{len(study.outcomes)} runs in {study.wall_time_s:.1f} s; "
          f"{', '.join(str(p) for p in paths.values())}, {len(figures)} figures in {args.out / 'figures'}")
    return 0
