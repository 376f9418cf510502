"""flexlambda paper: a reduced grid end to end (files, table rows, claims with numbers), and the measures."""
from __future__ import annotations

import csv
import json
import re
from pathlib import Path

import numpy as np
import pytest

from flexlambda.cli import main
from flexlambda.robot.study.claims import Run, lyapunov_rise, recovery_time, settling_time
from flexlambda.robot.study.study import CONTROLLERS, DECOUPLED_CONTROLLERS

CLAIM_HEADING = re.compile(r"^## (HOLDS|FAILS|NOT EVALUATED): (.+)$", re.M)


def _paper(tmp_path: Path, *args: str) -> Path:
    """One warm worker: the xdist workers keep both cores busy already, and a second one only adds its
    start (the results do not depend on the count; the pool's own tests run several)."""
    out = tmp_path / "paper"
    assert main(["paper", "--out", str(out), "--no-progress", "--workers", "1", *args]) == 0
    return out


def _rows(out: Path) -> list[dict]:
    with open(out / "summary.csv", newline="") as handle:
        return list(csv.DictReader(handle))


def _claims(out: Path) -> dict[str, str]:
    return {title: verdict for verdict, title in CLAIM_HEADING.findall((out / "claims.md").read_text())}


# -- reference only: every claim decided ------------------------------------------------------

@pytest.fixture(scope="module")
def reference_study(once_per_run) -> Path:
    """One reduced study for the run, shared by the xdist workers that take these tests."""
    args = ("--reference-only", "--scenario", "undisturbed", "--scenario", "ee_force")
    return once_per_run("reference_study", lambda folder: _paper(folder, *args)) / "paper"


@pytest.mark.slow
def test_reference_only_writes_every_file(reference_study):
    out = reference_study
    for name in ("summary.md", "summary.csv", "claims.md"):
        assert (out / name).is_file()
    for scenario in ("undisturbed", "ee_force"):
        for controller in ("fl", "nlc", "nlc-dob", "nlc-mdob"):
            run = out / "runs" / scenario / controller / "reference"
            summary = json.loads((run / "summary.json").read_text())
            assert summary["scenario"] == scenario and summary["controller"] == controller
            header = (run / "result.csv").read_text().splitlines()[0].split(",")
            assert {"time", "x_ee", "e_abs", "strain", "strain_d", "lyapunov"} <= set(header)
            assert not (out / "runs" / scenario / controller / "cosim").exists()
            sensors = json.loads((out / "runs" / "sensors" / scenario / controller / "reference" / "summary.json")
                                 .read_text())
            assert summary["u_max"] == sensors["u_max"] == 150.0 and sensors["u_peak"] <= 150.0
    claims = (out / "claims.md").read_text()
    assert "## Under the paper-style decoupled gains" in claims  # the second gain design's verdicts
    for controller in DECOUPLED_CONTROLLERS:
        assert (out / "runs" / "decoupled" / "ee_force" / controller / "reference" / "summary.json").is_file()
    figures = {p.name for p in (out / "figures").glob("*.png")}
    assert {"fig06_e_abs_undisturbed.png", "fig07_strain_undisturbed.png", "fig10_e_abs_ee_force.png",
            "fig11_strain_ee_force.png", "lyapunov_initial_error.png"} <= figures
    assert "cosim_deviation.png" not in figures


@pytest.mark.slow
def test_reference_only_table_says_so_loudly(reference_study):
    rows = _rows(reference_study)
    assert [(r["scenario"], r["controller"]) for r in rows] == [
        (s, c) for s in ("undisturbed", "ee_force") for c in CONTROLLERS]
    for row in rows:
        assert float(row["e_abs_max_mm"]) >= float(row["e_abs_rms_mm"]) >= 0
        assert row["cosim_deviation_mm"] == "not run"
    assert "CO-SIMULATION NOT RUN" in (reference_study / "summary.md").read_text()
    assert "CO-SIMULATION NOT RUN" in (reference_study / "claims.md").read_text()


@pytest.mark.slow
def test_every_claim_is_decided_with_numbers(reference_study):
    text = (reference_study / "claims.md").read_text()
    claims = _claims(reference_study)
    assert len(claims) == 7
    # friction is not in this grid: the claims over all disturbed tasks are decided on ee_force alone
    assert all(verdict in ("HOLDS", "FAILS") for verdict in claims.values())
    for section in text.split("\n## ")[1:]:
        assert re.search(r"\d+(\.\d+)? (mm|ms|µstrain)|\d+(\.\d+)?%", section), section.splitlines()[0]
    rows = {(r["scenario"], r["controller"]): float(r["e_abs_max_mm"]) for r in _rows(reference_study)}
    smallest = all(rows[(s, "nlc-dob")] < min(rows[(s, "fl")], rows[(s, "nlc")]) for s in ("undisturbed", "ee_force"))
    title = next(t for t in claims if t.startswith("nlc-dob has the smallest"))
    assert claims[title] == ("HOLDS" if smallest else "FAILS")


# -- with the co-simulation -------------------------------------------------------------------

@pytest.fixture(scope="module")
def built_system(robot_fmus) -> Path:
    return robot_fmus["ssp"]


@pytest.mark.slow
def test_cosimulation_next_to_the_reference(tmp_path, built_system):
    out = _paper(tmp_path, "--ssp", str(built_system), "--scenario", "ee_force",
                 "--controller", "nlc-dob", "--controller", "nlc-mdob")
    rows = _rows(out)
    assert [(r["scenario"], r["controller"]) for r in rows] == [("ee_force", "nlc-dob"), ("ee_force", "nlc-mdob")]
    for row in rows:
        run = out / "runs" / "ee_force" / row["controller"]
        cosim = json.loads((run / "cosim" / "summary.json").read_text())
        assert cosim["scenario"] == "ee_force" and cosim["algorithm"] == "gauss-seidel"
        header = (run / "cosim" / "result.csv").read_text().splitlines()[0].split(",")
        assert header[:6] == ["time", "x_ee", "y_ee", "x_ee_d", "y_ee_d", "e_abs"]
        assert float(row["cosim_e_abs_max_mm"]) == pytest.approx(cosim["e_abs_max"] * 1e3)
        # the co-simulation runs the same experiment: within 0.05 mm of the reference
        assert float(row["cosim_deviation_mm"]) < 0.05
        assert 0 < float(row["u_peak_N"]) <= 150 and float(row["time_at_limit_ms"]) == 0
    # the same runs on the sensors (measurement = sensors), reference and co-simulation
    with open(out / "summary_sensors.csv", newline="") as handle:
        sensors = list(csv.DictReader(handle))
    assert [(r["scenario"], r["controller"]) for r in sensors] == [("ee_force", "nlc-dob"), ("ee_force", "nlc-mdob")]
    for row in sensors:
        cosim = json.loads((out / "runs" / "sensors" / "ee_force" / row["controller"] / "cosim" / "summary.json")
                           .read_text())
        assert float(row["cosim_u_peak_N"]) == pytest.approx(cosim["u_peak"])
        assert float(row["u_peak_N"]) <= 150 and float(row["cosim_u_peak_N"]) <= 150
        assert float(row["cosim_deviation_mm"]) < 0.05
        assert float(row["e_abs_max_mm"]) > 1.0  # the EE force is there
    assert "On the sensors" in (out / "summary.md").read_text()
    assert (out / "figures" / "cosim_deviation.png").is_file()
    assert (out / "figures" / "drive_forces.png").is_file()
    claims = _claims(out)
    mine = next(t for t in claims if t.startswith("nlc-mdob has a smaller"))
    assert claims[mine] in ("HOLDS", "FAILS")
    assert claims[next(t for t in claims if t.startswith("max e-abs"))] == "NOT EVALUATED"  # fl, nlc not run
    assert "On the co-simulation runs" in (out / "claims.md").read_text()


def test_bad_input_is_one_line(tmp_path, capsys):
    assert main(["paper", "--out", str(tmp_path), "--workers", "0", "--reference-only"]) == 2
    assert main(["paper", "--out", str(tmp_path), "--ssp", str(tmp_path / "missing.ssp")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all(line.startswith("flexlambda paper: error:") for line in err)


# -- the measures -----------------------------------------------------------------------------

def _run(t, **columns) -> Run:
    return Run({"time": t + 0.2, **columns}, {}, t_m=0.2, T=0.5)


def test_settling_time():
    t = np.arange(0, 0.7001, 1e-3)
    decaying = np.where(t > 0.5, 1e-5 * np.exp(-(t - 0.5) / 0.02), 0.0)
    run = _run(t, strain=decaying, strain_d=np.zeros_like(t))
    assert settling_time(run, 1e-6) == pytest.approx(0.02 * np.log(10), abs=1.5e-3)
    assert settling_time(run, 1e-4) == 0.0
    forced = _run(t, strain=1e-5 * np.sin(40 * t), strain_d=np.zeros_like(t))
    assert settling_time(forced, 1e-6) == float("inf")


def test_recovery_time():
    t = np.arange(0, 0.7001, 1e-3)
    e = np.where((t >= 0.1) & (t < 0.4), 2e-3 * np.exp(-(t - 0.1) / 0.03), 0.0)
    t_r, peak = recovery_time(_run(t, e_abs=e), 0.1)
    assert peak == pytest.approx(2e-3) and t_r == pytest.approx(0.03 * np.log(2), abs=1.5e-3)
    held = np.where((t >= 0.1) & (t <= 0.4), 6e-3, 0.0)
    assert recovery_time(_run(t, e_abs=held), 0.1)[0] == float("inf")


def test_lyapunov_rise():
    V = np.array([1.0, 0.8, 0.85, 0.5, 0.6, 0.1])
    rise, k = lyapunov_rise(V)
    assert rise == pytest.approx(0.1) and k == 4
    assert lyapunov_rise(np.array([3.0, 2.0, 1.0]))[0] == 0.0
