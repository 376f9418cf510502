"""lq-kf in the study: on the grid of `flexlambda paper`, and its results on the sensors within the
drive limit, as the reference and as the co-simulation, for the robot's EE mass and a lighter one."""
import numpy as np
import pytest

from flexlambda.robot.control.kinds import KINDS
from flexlambda.robot.study.cosim_profile import robot_cosimulate
from flexlambda.robot.study.reference import run_reference
from flexlambda.robot.study.study import CONTROLLERS, grid_tasks
from flexlambda.robot.study.system import component_parameters

SENSORS = ["controller.measurement=sensors"]


def test_lq_kf_is_on_the_paper_grid_in_both_measurement_modes(tmp_path):
    assert "lq-kf" in KINDS and "lq-kf" in CONTROLLERS
    kinds = {t.kind for t in grid_tasks(tmp_path, controllers=("lq-kf",), lyapunov=False) if t.controller == "lq-kf"}
    assert {"sensors"} < kinds  # the ideal channels' task besides the sensors'


@pytest.mark.slow
def test_it_tracks_the_ee_force_within_the_limit_and_the_cosimulation_agrees(robot_build):
    """With the exact channels reference and co-simulation follow the same path (0.05 mm); on the
    sensors the high-gain loop amplifies the coupling's differences through the encoders' rounding
    into different readings, and the runs part by a few tenths of that (docs/results.md)."""
    tolerance = {"ideal": 0.05e-3, "sensors": 0.2e-3}
    for mode in ("ideal", "sensors"):
        params = [f"controller.measurement={mode}"]
        ref = run_reference(component_parameters("ee_force", "lq-kf", overrides=params), scenario="ee_force",
                            lyapunov=False)
        cos = robot_cosimulate(robot_build / "LambdaRobot.ssp", scenario="ee_force", controller="lq-kf",
                               params=params)
        assert ref.summary["u_peak"] <= 150.0 and cos.summary["u_peak"] <= 150.0
        dev = np.hypot(cos.column("x_ee") - ref.columns["x_ee"], cos.column("y_ee") - ref.columns["y_ee"]).max()
        assert dev < tolerance[mode]
        assert abs(cos.summary["e_abs_max"] - ref.summary["e_abs_max"]) < tolerance[mode]
        assert ref.summary["e_abs_max"] < 5.0e-3  # nlc-kf 3.49 mm, nlc-dob 8.03 mm on the sensors (docs/results.md)


@pytest.mark.slow
def test_an_ee_half_as_heavy_as_the_model_s_keeps_the_loop_stable():
    """At 0.1 kg (the model's 0.2) nlc-kf diverges; lq-kf's design for a lighter EE finishes."""
    summary = run_reference(component_parameters("combined", "lq-kf", overrides=[*SENSORS, "plant.m_ee=0.1"]),
                            lyapunov=False).summary
    assert summary["e_abs_max"] < 8e-3
    assert summary["u_peak"] <= 150.0


def test_the_design_s_own_ee_mass_does_not_show_in_the_undisturbed_loop():
    """The filter predicts what its lighter design EE takes for a disturbance along the path (w_ff) instead
    of learning it with a lag: on exact channels the undisturbed loop follows the feedforward to within a
    micrometre (0.44 mm when the filter learned it)."""
    summary = run_reference(component_parameters("undisturbed", "lq-kf"), lyapunov=False).summary
    assert summary["e_abs_max"] < 1e-6


def test_the_carts_that_stick_after_the_motion_do_not_hunt():
    """Under friction at rest the filter's cart force follows the sticking friction fast enough that the
    law's feedforward of it does not cancel the friction's damping: on the sensors the EE stays within
    0.2 mm for 2 s (at nlc-kf's cart drift of 10 000 N/s the carts and the first mode ring past 0.5 mm)."""
    params = component_parameters("friction", "lq-kf", overrides=SENSORS)
    summary = run_reference(params, scenario="friction", stop=2.0, lyapunov=False).summary
    assert summary["e_abs_max"] < 0.2e-3
    slow = component_parameters("friction", "lq-kf", overrides=[*SENSORS, "controller.lq_kf_cart_drift=10000"])
    assert run_reference(slow, scenario="friction", stop=2.0, lyapunov=False).summary["e_abs_max"] > 0.5e-3


def test_a_three_mode_plant_at_rest_stays_off_the_drive_limit():
    """The one-mode lq-kf on a three-mode plant: after the motion, at rest for 2 s more, the EE stays
    within a millimetre and the drives touch their limit for a few milliseconds at most (nlc-kf rides it
    for over a second there: docs/results.md). The noise-driven run differs in its last bits with the BLAS
    threads, so the bound on the time at the limit is not zero."""
    params = component_parameters("undisturbed", "lq-kf", overrides=[*SENSORS, "plant.n_modes=3"])
    summary = run_reference(params, scenario="undisturbed", stop=3.0, lyapunov=False).summary
    assert summary["e_abs_max"] < 1e-3
    assert summary["time_at_limit_s"] < 0.01


def test_nlc_kf_on_a_three_mode_plant_at_rest_stays_off_the_drive_limit():
    """nlc-kf's filter slows its modal load at rest (kf_rest_load_drift): on a three-mode plant the loop
    at the path's end no longer closes through the third mode onto the drive limit (with the fast modal
    load it rides the limit from about 1 s on)."""
    params = component_parameters("undisturbed", "nlc-kf", overrides=[*SENSORS, "plant.n_modes=3"])
    summary = run_reference(params, scenario="undisturbed", stop=3.0, lyapunov=False).summary
    assert summary["e_abs_max"] < 1e-3
    assert summary["time_at_limit_s"] < 0.01
    fast = component_parameters("undisturbed", "nlc-kf",
                                overrides=[*SENSORS, "plant.n_modes=3", "controller.kf_rest_load_drift=300"])
    assert run_reference(fast, scenario="undisturbed", stop=3.0, lyapunov=False).summary["time_at_limit_s"] > 0.5
