"""What lq-kf would gain from knowing the EE mass: its shipped design against designs made for the true EE.

    python bench/bench_design_mass.py [--workers 2]

lq-kf's filter and gains are designed for one EE mass, ``lq_design_mass_factor``
times the model's (docs/control.md §10). A design lighter than the true EE
costs tracking; one heavier diverges. This table runs, on the sensors, the
nominal ee_force and combined tasks and two corners of the robust sweep
(docs/sweep.md: combined with the EE at the range's ends, 0.10 and 0.30 kg,
friction x0.5 or x1.5 and the EE force x1.5), each with

- the shipped design (one design mass for every EE), with its EE weight
  ``lq_ee_error`` and a stiffer one;
- designs that know the run's EE mass: the design mass is ``share`` times
  the true one, the same share at every EE. That is what a design scheduled
  on an online estimate of the EE mass could reach at best.

Each cell: max e-abs [mm], peak drive force [N], time at the limit [ms], or
where the loop left the workspace. docs/control.md §10 quotes this table.
"""
from __future__ import annotations

import argparse
import os
from concurrent.futures import ProcessPoolExecutor

import flexlambda  # noqa: F401  first: it sets one BLAS thread before numpy loads, as the command line runs

from bench_plant_modes import cell, one_run  # noqa: E402
from flexlambda.robot.study.system import component_parameters  # noqa: E402

CONTROLLER = "lq-kf"
EE_WEIGHTS = (5e-4, 3e-4)  # [m] lq_ee_error: the shipped and a stiffer one
SHARES = (0.675, 0.85, 1.0)  # design mass / true EE mass, for the designs that know it


def cases() -> dict[str, tuple[str, dict[str, float]]]:
    """Task and plant/friction/load values of each column, from the nominal parameters."""
    nominal = component_parameters("combined", CONTROLLER)
    m, fc, fs = (float(nominal[c][n]) for c, n in (("plant", "m_ee"), ("friction", "Fc"), ("friction", "Fs")))
    a_step, a_sin = float(nominal["load"]["A_step"]), float(nominal["load"]["A_sin"])

    def corner(m_ee: float, friction: float) -> dict[str, float]:
        values = {"plant.m_ee": m_ee, "friction.Fc": friction * fc, "friction.Fs": friction * fs,
                  "load.A_step": 1.5 * a_step, "load.A_sin": 1.5 * a_sin}
        return {name: round(value, 12) for name, value in values.items()}  # 0.3, not 0.30000000000000004

    return {"ee_force": ("ee_force", {"plant.m_ee": m}), "combined": ("combined", {"plant.m_ee": m}),
            "light corner": ("combined", corner(0.5 * m, 0.5)), "heavy corner": ("combined", corner(1.5 * m, 1.5))}


def designs(shipped_factor: float) -> list[tuple[str, float, object]]:
    """(label, lq_ee_error, factor): factor a number (the shipped: one for every EE) or a share of the true EE."""
    rows = [(f"shipped: {shipped_factor:g} x the model's EE", w, shipped_factor) for w in EE_WEIGHTS]
    rows += [(f"knows the EE: {share:g} x the true EE", w, ("share", share)) for share in SHARES
             for w in EE_WEIGHTS]
    return rows


def _run(job):
    scenario, extra = job
    return one_run(scenario, CONTROLLER, 1, extra)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    args = parser.parse_args()
    nominal = component_parameters("combined", CONTROLLER)
    model_mass = float(nominal["controller"]["m_ee"])
    columns = cases()
    table = designs(float(nominal["controller"]["lq_design_mass_factor"]))
    jobs = []
    for _, weight, factor in table:
        for scenario, values in columns.values():
            design = round(factor[1] * values["plant.m_ee"] / model_mass, 12) if isinstance(factor, tuple) else factor
            extra = [f"{name}={value!r}" for name, value in values.items()]
            jobs.append((scenario, extra + [f"controller.lq_design_mass_factor={design!r}",
                                            f"controller.lq_ee_error={weight!r}"]))
    with ProcessPoolExecutor(max(1, args.workers)) as pool:
        runs = list(pool.map(_run, jobs))
    print(f"lq-kf on the sensors; the model's EE {model_mass:g} kg; columns: " + "; ".join(
        f"{name} = {scenario}, " + ", ".join(f"{k} {v:g}" for k, v in values.items())
        for name, (scenario, values) in columns.items()))
    print("| design | lq_ee_error [mm] | " + " | ".join(columns) + " |")
    print("|---|---:|" + "---|" * len(columns))
    for i, (label, weight, _) in enumerate(table):
        row = runs[i * len(columns):(i + 1) * len(columns)]
        print(f"| {label} | {weight * 1e3:g} | " + " | ".join(map(cell, row)) + " |")


if __name__ == "__main__":
    main()
