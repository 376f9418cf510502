"""The study's summary table (scenario x controller) as Markdown and CSV, and the claims as Markdown."""
from __future__ import annotations

import csv
import io
from pathlib import Path

# (CSV name, Markdown heading) in table order
FIELDS = (
    ("scenario", "scenario"),
    ("controller", "controller"),
    ("e_abs_max_mm", "max e-abs [mm]"),
    ("e_abs_rms_mm", "RMS e-abs [mm]"),
    ("strain_residual_ustrain", "residual strain [µstrain]"),
    ("wall_time_reference_s", "wall ref. [s]"),
    ("cosim_e_abs_max_mm", "co-sim max e-abs [mm]"),
    ("wall_time_cosim_s", "wall co-sim [s]"),
    ("cosim_deviation_mm", "co-sim − ref. [mm]"),
    ("u_peak_N", "peak drive force [N]"),
    ("time_at_limit_ms", "at the limit [ms]"),
)
# the grid on the sensors: tracking and drive forces, reference and co-simulation
SENSOR_FIELDS = (
    ("scenario", "scenario"),
    ("controller", "controller"),
    ("e_abs_max_mm", "max e-abs [mm]"),
    ("e_abs_rms_mm", "RMS e-abs [mm]"),
    ("u_peak_N", "peak drive force [N]"),
    ("time_at_limit_ms", "at the limit [ms]"),
    ("cosim_e_abs_max_mm", "co-sim max e-abs [mm]"),
    ("cosim_u_peak_N", "co-sim peak force [N]"),
    ("cosim_time_at_limit_ms", "co-sim at the limit [ms]"),
    ("cosim_deviation_mm", "co-sim − ref. [mm]"),
)
NOT_RUN = "not run"


def summary_rows(outcomes, kind: str = "grid") -> list[dict]:
    """One row per run of ``kind`` (grid or sensors); the metrics are the reference's, the
    co-simulation's are beside them."""
    rows = []
    for o in outcomes:
        if o.task.kind != kind:
            continue
        ref = o.reference
        row = {"scenario": o.task.scenario, "controller": o.task.controller,
               "e_abs_max_mm": ref["e_abs_max"] * 1e3, "e_abs_rms_mm": ref["e_abs_rms"] * 1e3,
               "strain_residual_ustrain": ref["strain_residual"] * 1e6,
               "wall_time_reference_s": ref["wall_time_s"], "u_peak_N": ref["u_peak"],
               "time_at_limit_ms": ref["time_at_limit_s"] * 1e3}
        if o.cosim is not None:
            row.update(cosim_e_abs_max_mm=o.cosim["e_abs_max"] * 1e3, wall_time_cosim_s=o.cosim["wall_time_s"],
                       cosim_deviation_mm=o.deviation * 1e3, cosim_u_peak_N=o.cosim["u_peak"],
                       cosim_time_at_limit_ms=o.cosim["time_at_limit_s"] * 1e3)
        else:
            failed = "failed" if o.cosim_error else NOT_RUN
            row.update(cosim_e_abs_max_mm=failed, wall_time_cosim_s=failed, cosim_deviation_mm=failed,
                       cosim_u_peak_N=failed, cosim_time_at_limit_ms=failed)
        rows.append(row)
    return rows


def _cell(value) -> str:
    if isinstance(value, float):
        return f"{value:.4g}" if abs(value) >= 1e-3 or value == 0 else f"{value:.2e}"
    return str(value)


def markdown_table(rows: list[dict], fields=FIELDS) -> str:
    lines = ["| " + " | ".join(head for _, head in fields) + " |",
             "|" + "|".join("---" if i < 2 else "---:" for i in range(len(fields))) + "|"]
    for row in rows:
        lines.append("| " + " | ".join(_cell(row[name]) for name, _ in fields) + " |")
    return "\n".join(lines) + "\n"


def csv_table(rows: list[dict], fields=FIELDS) -> str:
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=[name for name, _ in fields], lineterminator="\n",
                            extrasaction="ignore")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in row.items()})
    return buffer.getvalue()


def sensors_markdown(study) -> str:
    """The section of the grid on the sensors, or nothing when the study did not run it."""
    runs = study.sensor_runs
    if not runs:
        return ""
    limits = sorted({f"{o.reference['u_max']:g} N" for o in runs})
    return ("\n## On the sensors (measurement = sensors)\n\n"
            "The same grid with the controllers reading the encoders and the two strain gauges through the "
            "state estimator (docs/control.md), the drive limit " + ", ".join(limits) + " per drive. "
            "Peak drive force over both drives; at the limit = time either drive is saturated.\n\n"
            + markdown_table(summary_rows(runs, "sensors"), SENSOR_FIELDS))


def cosim_banner(study) -> str:
    """The line that says where the co-simulation numbers come from, or loudly that there are none."""
    if study.cosimulated:
        failed = [o for o in study.grid if o.cosim_error]
        done = [o.cosim for o in study.grid if o.cosim is not None]
        how = ", ".join(sorted({f"{c['step'] * 1e3:g} ms, {c['algorithm']}" for c in done})) or "no run finished"
        text = f"Co-simulation ({how}) of {study.cosim_note}."
        if failed:
            text += " FAILED runs: " + "; ".join(f"{o.task.scenario}/{o.task.controller}: {o.cosim_error}"
                                                 for o in failed)
        return text
    return (f"**CO-SIMULATION NOT RUN: {study.cosim_note}. Every number below is the monolithic reference; "
            "there are no co-simulation results.**")


def summary_markdown(study) -> str:
    grid = study.grid
    steps = sorted({o.reference["step"] for o in grid})
    return ("# flexlambda paper: summary\n\n"
            + cosim_banner(study) + "\n\n"
            + "Metrics of the monolithic reference (recorded every "
            + ", ".join(f"{h * 1e3:g} ms" for h in steps)
            + "); max/RMS e-abs over the whole run, residual strain = half the peak-to-peak strain after the "
              "motion end (t − t_m > T); co-sim − ref. = max ‖x_ee,cosim − x_ee,ref‖ over the run.\n\n"
            + markdown_table(summary_rows(grid))
            + sensors_markdown(study)
            + f"\nWall time of the whole study: {study.wall_time_s:.1f} s.\n")


def decoupled_claims(study) -> list | None:
    """The claims decided again on the references with the paper-style decoupled gains (None without them)."""
    from .claims import evaluate

    runs = study.decoupled_runs
    if not runs:
        return None
    scenarios = tuple(dict.fromkeys(o.task.scenario for o in study.grid))
    return evaluate(runs, scenarios, "reference")


def decoupled_markdown(claims, decoupled) -> str:
    """Each claim under both gain designs, the flips first named."""
    if not decoupled:
        return ""
    by_title = {c.title: c for c in claims}
    flips = [c.title for c in decoupled if c.title in by_title and by_title[c.title].verdict != c.verdict]
    lines = ["## Under the paper-style decoupled gains\n",
             "The same claims decided on the references with K_P = ω² I, K_D = 2ζω I on the actuated coordinates "
             "s1, s2 only (fl's ω and ζ, gains.ssv; no feedback of the passive and elastic coordinates) instead "
             "of the LQR gains. " + (f"Verdicts that flip: {len(flips)} ({'; '.join(flips)})." if flips
                                     else "No verdict flips.") + "\n"]
    for claim in decoupled:
        lqr = by_title.get(claim.title)
        lines.append(f"### {lqr.verdict if lqr else '?'} with the LQR, {claim.verdict} decoupled: {claim.title}\n")
        lines.extend(f"- {line}" for line in claim.details)
        lines.append("")
    return "\n".join(lines)


def claims_markdown(claims, cosim_claims=None, study=None) -> str:
    lines = ["# flexlambda paper: the claims\n"]
    if study is not None:
        lines.append(cosim_banner(study) + " The claims are decided on the monolithic reference runs"
                     + (", and re-decided on the co-simulation runs below." if cosim_claims else ".") + "\n")
    for claim in claims:
        lines.append(f"## {claim.verdict}: {claim.title}\n")
        lines.append(f"Measure: {claim.measure}.\n")
        lines.extend(f"- {line}" for line in claim.details)
        if claim.holds is None:
            lines.append("- not decided: this study did not include every run the claim needs")
        lines.append("")
    if cosim_claims:
        lines.append("## On the co-simulation runs\n")
        by_title = {c.title: c for c in claims}
        for claim in cosim_claims:
            same = by_title.get(claim.title)
            agree = "same verdict" if same and same.verdict == claim.verdict else "DIFFERENT verdict"
            lines.append(f"- {claim.verdict}: {claim.title} ({agree})")
        lines.append("")
    return "\n".join(lines)


def claims_console(claims) -> str:
    return "\n".join(f"{c.verdict:>6}  {c.title}\n" + "\n".join(f"        {d}" for d in c.details) for c in claims)


def write_tables(study, claims, cosim_claims, out: Path) -> dict[str, Path]:
    out.mkdir(parents=True, exist_ok=True)
    paths = {"summary.md": out / "summary.md", "summary.csv": out / "summary.csv", "claims.md": out / "claims.md"}
    paths["summary.md"].write_text(summary_markdown(study))
    paths["summary.csv"].write_text(csv_table(summary_rows(study.grid)))
    if study.sensor_runs:
        paths["summary_sensors.csv"] = out / "summary_sensors.csv"
        paths["summary_sensors.csv"].write_text(csv_table(summary_rows(study.sensor_runs, "sensors"), SENSOR_FIELDS))
    paths["claims.md"].write_text(claims_markdown(claims, cosim_claims, study)
                                  + decoupled_markdown(claims, decoupled_claims(study)))
    return paths
