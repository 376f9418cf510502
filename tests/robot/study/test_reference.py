"""The monolithic reference (``flexlambda reference``): what it must show.

- undisturbed, the flexible-model controllers track the path: max e-abs
  below 0.01 mm (the sampled feedforward is exact on the exact model);
- ``nlc-mdob`` beats ``nlc-dob`` in every disturbed task, by at least a factor
  two where an EE force acts;
- the Lyapunov function (16) is evaluated along the ``nlc-dob`` runs;
- invalid input ends with one line on stderr and a non-zero exit status.
"""
import os
import re
import shutil
import subprocess
import sys

import numpy as np
import pytest

from flexlambda import cli
from flexlambda.robot.parameters import project_ssp_dir
from flexlambda.robot.control.controllers import build_controller
from flexlambda.robot.model.plant import start_state
from flexlambda.robot.model.robot import RobotModel
from flexlambda.robot.study.reference import LyapunovProbe, run_reference
from flexlambda.robot.study.system import component_parameters


@pytest.fixture(scope="module")
def run():
    """``run(scenario, controller)``: the summary and columns of one reference run, each run once."""
    done = {}

    def run(scenario, controller):
        if (scenario, controller) not in done:
            done[scenario, controller] = run_reference(component_parameters(scenario, controller),
                                                       scenario=scenario)
        return done[scenario, controller]
    return run


def e_max_mm(result):
    return result.summary["e_abs_max"] * 1e3


@pytest.mark.parametrize("controller", ["nlc", "nlc-dob"])
def test_undisturbed_flexible_controllers_track_the_path(run, controller):
    result = run("undisturbed", controller)
    err = np.hypot(result.columns["x_ee"] - result.columns["x_ee_d"], result.columns["y_ee"] - result.columns["y_ee_d"])
    assert result.summary["e_abs_max"] == pytest.approx(err.max(), rel=1e-12)
    print(f"undisturbed / {controller}: max e_abs {e_max_mm(result):.3g} mm")
    assert e_max_mm(result) < 0.01


def test_friction_mdob_beats_dob(run):
    dob, mdob = e_max_mm(run("friction", "nlc-dob")), e_max_mm(run("friction", "nlc-mdob"))
    print(f"friction: max e_abs nlc-dob {dob:.4g} mm, nlc-mdob {mdob:.4g} mm")
    assert mdob < dob


@pytest.mark.parametrize("scenario", ["ee_force", "combined"])
def test_ee_force_mdob_at_most_half_of_dob(run, scenario):
    dob, mdob = e_max_mm(run(scenario, "nlc-dob")), e_max_mm(run(scenario, "nlc-mdob"))
    print(f"{scenario}: max e_abs nlc-dob {dob:.4g} mm, nlc-mdob {mdob:.4g} mm")
    assert mdob <= 0.5 * dob


@pytest.mark.parametrize("scenario", ["undisturbed", "friction", "ee_force", "combined"])
def test_lyapunov_function_along_nlc_dob(run, scenario):
    V = run(scenario, "nlc-dob").columns["lyapunov"]
    assert np.all(np.isfinite(V))
    assert V.min() >= 0.0  # a sum of positive-definite quadratic forms, eq. (16)
    assert V.max() > 0.0


def test_the_lyapunov_values_of_a_run_are_eq_16_row_by_row():
    """LyapunovProbe computes V for all rows at once; here eq. (16) for each row on its own."""
    params = component_parameters("combined", "nlc-dob")
    model = RobotModel(params["plant"])
    ctrl = build_controller(params["controller"], model=model)
    rng = np.random.default_rng(2)
    x0 = start_state(model, params["plant"])
    times = np.array([0.0, 0.25, 0.4])
    probe = LyapunovProbe(ctrl, model)
    states = []
    for k in range(len(times)):
        x = x0 + np.r_[rng.normal(size=3) * [1e-3, 1e-3, 1e-4], rng.normal(size=3) * 0.05]
        states.append(model.expand(x))
    rows = {"time": times, **{name: rng.normal(size=len(times)) for name in
                              ("F_fric1", "F_fric2", "f_ee_x", "f_ee_y", "d_hat1", "d_hat2")}}
    pair = lambda a, b: np.column_stack([rows[a], rows[b]])  # noqa: E731
    V = probe.values(times, np.array([np.r_[q, qd] for q, qd in states]), pair("F_fric1", "F_fric2"),
                     pair("f_ee_x", "f_ee_y"), pair("d_hat1", "d_hat2"))
    P, A, H = probe.P, probe.A, probe.H
    for k, (q, qd) in enumerate(states):
        q_d, qd_d, _, _ = ctrl.table.sample(times[k])
        e, ed = q[:2] - q_d[:2], qd[:2] - qd_d[:2]
        M, _, Bu = model.reduced(q, qd)
        Q = model.applied_forces(q, [rows["F_fric1"][k], rows["F_fric2"][k]], [rows["f_ee_x"][k], rows["f_ee_y"][k]])
        d_a = np.linalg.solve(Bu.T @ Bu, Bu.T @ (M @ (model.accel(q, qd, Q) - model.accel(q, qd))))
        e_d = d_a - [rows["d_hat1"][k], rows["d_hat2"][k]]
        assert V[k] == pytest.approx(ed @ P @ ed + e @ A @ e + e_d @ H @ e_d, rel=1e-12)


# -- invalid input ----------------------------------------------------------------------

@pytest.fixture
def nan_ssp_dir(tmp_path):
    """A copy of ssp/ whose robot.ssv has one Real set to NaN."""
    folder = tmp_path / "ssp"
    shutil.copytree(project_ssp_dir(), folder)
    robot = folder / "robot.ssv"
    text, count = re.subn(r'(name="E"><ssv:Real value=")[^"]*"', r'\1nan"', robot.read_text())
    assert count == 1
    robot.write_text(text)
    return folder


INVALID = {
    "unknown scenario": ["--scenario", "windy", "--controller", "nlc"],
    "unknown controller": ["--scenario", "undisturbed", "--controller", "pid"],
    "zero step": ["--scenario", "undisturbed", "--controller", "nlc", "--step", "0"],
    "negative stop": ["--scenario", "undisturbed", "--controller", "nlc", "--stop", "-1"],
    "infinite step": ["--scenario", "undisturbed", "--controller", "nlc", "--step", "inf"],
    "infinite stop": ["--scenario", "undisturbed", "--controller", "nlc", "--stop", "inf"],
    "NaN parameter": ["--scenario", "undisturbed", "--controller", "nlc"],
}


@pytest.mark.parametrize("case", list(INVALID))
def test_invalid_input_is_a_one_line_error(case, tmp_path, nan_ssp_dir, monkeypatch, capsys):
    if case == "NaN parameter":
        monkeypatch.setenv("FLEXLAMBDA_SSP_DIR", str(nan_ssp_dir))
    monkeypatch.setattr(sys, "argv", list(sys.argv))  # cli.main rewrites it
    out = tmp_path / "out"
    code = cli.main(["reference", *INVALID[case], "--out", str(out)])
    err = capsys.readouterr().err
    assert code != 0
    assert len(err.strip().splitlines()) == 1, err
    assert err.startswith("flexlambda reference: error:"), err
    assert not out.exists()


@pytest.mark.parametrize("case", ["unknown controller", "NaN parameter", "infinite stop"])
def test_invalid_input_from_the_shell(case, tmp_path, nan_ssp_dir):
    env = dict(os.environ)
    if case == "NaN parameter":
        env["FLEXLAMBDA_SSP_DIR"] = str(nan_ssp_dir)
    proc = subprocess.run([sys.executable, "-m", "flexlambda.cli", "reference", *INVALID[case],
                           "--out", str(tmp_path / "out")], capture_output=True, text=True, env=env,
                          cwd=tmp_path)
    assert proc.returncode != 0
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    print(f"{case}: exit {proc.returncode}: {lines[0]}")
