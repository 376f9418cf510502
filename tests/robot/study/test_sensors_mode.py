"""The closed loop on the sensors (measurement = sensors), as the reference and as the co-simulation.

- the co-simulation of the FMUs (the plant's sensor channels wired to the
  controller's inputs) runs the experiment of the monolithic reference: bit
  for bit when no coupling error exists (undisturbed), within 0.05 mm under
  the disturbances (nlc, nlc-dob; issue 6's tolerance);
- every model-based controller stays in the millimetre range on the sensors,
  within the 150 N drive limit, and summary.json says how long it spent there;
- the ideal measurement is today's simulation.
"""
import numpy as np
import pytest

from flexlambda.cosim.errors import UserError

from flexlambda.robot.study.cosim_profile import robot_cosimulate
from flexlambda.robot.study.reference import run_reference
from flexlambda.robot.study.system import component_parameters

SENSORS = ["controller.measurement=sensors"]


def both(ssp, scenario, controller, extra=()):
    params = [*SENSORS, *extra]
    ref = run_reference(component_parameters(scenario, controller, overrides=params), scenario=scenario,
                        lyapunov=False)
    cos = robot_cosimulate(ssp, scenario=scenario, controller=controller, params=params)
    dev = np.hypot(cos.column("x_ee") - ref.columns["x_ee"], cos.column("y_ee") - ref.columns["y_ee"]).max()
    return ref, cos, dev


def test_undisturbed_the_cosimulation_is_the_reference(robot_build):
    ref, cos, dev = both(robot_build / "LambdaRobot.ssp", "undisturbed", "nlc-mdob")
    assert dev == 0.0
    # (the co-simulation records a command in the row after its sample: the controller's output after the step)
    assert np.array_equal(cos.column("u1")[1:], ref.columns["u1"][:-1])
    assert cos.summary["u_peak"] == ref.summary["u_peak"]
    assert ref.summary["e_abs_max"] < 0.5e-3  # the noise costs 0.1 mm (ideal: 2e-7 mm)


@pytest.mark.parametrize("scenario, controller", [("combined", "nlc-dob"), ("friction", "nlc")])
def test_disturbed_the_cosimulation_agrees_with_the_reference(robot_build, scenario, controller):
    ref, cos, dev = both(robot_build / "LambdaRobot.ssp", scenario, controller)
    print(f"{scenario}/{controller}: ref {ref.summary['e_abs_max'] * 1e3:.4g} mm, {ref.summary['u_peak']:.1f} N; "
          f"cosim {cos.summary['e_abs_max'] * 1e3:.4g} mm, {cos.summary['u_peak']:.1f} N; deviation {dev * 1e3:.3g} mm")
    assert dev < 0.05e-3
    assert cos.summary["u_peak"] <= 150.0 and "time_at_limit_s" in cos.summary
    assert abs(cos.summary["e_abs_max"] - ref.summary["e_abs_max"]) < 0.05e-3


DELAY = ["plant.measurement_delay=0.001", "controller.measurement_delay=0.001"]


@pytest.mark.parametrize("controller, bound_mm", [("nlc-dob", 10.0), ("lq-kf", 5.0)])
def test_a_delayed_measurement_runs_in_both(robot_build, controller, bound_mm):
    ref, cos, dev = both(robot_build / "LambdaRobot.ssp", "ee_force", controller, DELAY)
    assert dev < 0.2e-3  # lq-kf: its stiff loop on the quantized readings (docs/results.md)
    assert ref.summary["e_abs_max"] < bound_mm * 1e-3


@pytest.mark.slow
@pytest.mark.parametrize("controller", ["nlc-kf", "lq-kf"])
def test_the_filters_that_model_the_disturbance_take_a_known_delay_into_account(controller):
    """With the delay known their filter predicts through it (docs/control.md §6, "Delay"): the run stays near
    the undelayed one. Unknown, the filter takes the delay for a disturbance and the drives ride their limit."""
    def run(extra):
        return run_reference(component_parameters("combined", controller, overrides=[*SENSORS, *extra]),
                             lyapunov=False).summary
    plain, known, unknown = run([]), run(DELAY), run(DELAY[:1])
    assert known["e_abs_max"] < 1.1 * plain["e_abs_max"]
    assert known["time_at_limit_s"] < 0.01
    assert unknown["time_at_limit_s"] > 0.3


@pytest.mark.parametrize("controller, bound_mm", [("nlc", 10.0), ("nlc-dob", 10.0), ("nlc-mdob", 5.0),
                                                 ("nlc-kf", 5.0)])
def test_on_the_sensors_the_laws_stay_in_the_millimetre_range(controller, bound_mm):
    summary = run_reference(component_parameters("combined", controller, overrides=SENSORS),
                            lyapunov=False).summary
    assert summary["e_abs_max"] < bound_mm * 1e-3
    assert summary["u_peak"] <= 150.0
    assert summary["time_at_limit_s"] < 0.05


@pytest.mark.slow
def test_nlc_kf_rejects_the_ee_force_better_than_nlc_mdob_on_the_sensors():
    """The filter that models the load (docs/control.md §8) against the momentum observer on estimates."""
    e = {c: run_reference(component_parameters("ee_force", c, overrides=SENSORS), lyapunov=False).summary["e_abs_max"]
         for c in ("nlc-mdob", "nlc-kf")}
    assert e["nlc-kf"] < 0.9 * e["nlc-mdob"]


@pytest.mark.slow
@pytest.mark.parametrize("controller", ["nlc-kf", "lq-kf"])
def test_a_known_actuation_delay_is_computed_ahead_for(controller):
    """Drives that apply each command a sample late (``drive_delay``, as behind a link): told so
    (``actuation_delay``), the controller computes for the instant its command takes effect and stays near
    the undelayed run; not told, its filter takes the lag for a disturbance and the drives ride their limit."""
    def run(extra, drive_delay):
        return run_reference(component_parameters("combined", controller, overrides=[*SENSORS, *extra]),
                             lyapunov=False, drive_delay=drive_delay).summary
    plain = run([], 0.0)
    known, unknown = run(["controller.actuation_delay=0.001"], 1e-3), run([], 1e-3)
    assert known["e_abs_max"] < 1.1 * plain["e_abs_max"]
    assert known["time_at_limit_s"] < 0.01
    assert unknown["time_at_limit_s"] > 0.3


def test_an_actuation_delay_needs_the_sensors_and_whole_samples():
    with pytest.raises(UserError, match="needs measurement = sensors"):
        run_reference(component_parameters("undisturbed", "nlc", overrides=["controller.actuation_delay=0.001"]))
    with pytest.raises(UserError, match="whole number of samples"):
        run_reference(component_parameters("undisturbed", "lq-kf",
                                           overrides=[*SENSORS, "controller.actuation_delay=0.0015"]))
    with pytest.raises(UserError, match="drive_delay"):
        run_reference(component_parameters("undisturbed", "nlc"), drive_delay=5e-4)


def test_the_controller_fmu_takes_the_actuation_delay(robot_build):
    """The Controller FMU computes ahead as the reference's controller does: undisturbed, where the two
    couple alike, bit for bit (on this immediate plant the mismatch costs tracking; it only shows the path)."""
    ref, cos, dev = both(robot_build / "LambdaRobot.ssp", "undisturbed", "lq-kf", ["controller.actuation_delay=0.001"])
    plain = run_reference(component_parameters("undisturbed", "lq-kf", overrides=SENSORS), lyapunov=False)
    assert dev == 0.0
    assert abs(ref.summary["e_abs_max"] - plain.summary["e_abs_max"]) > 1e-5  # the parameter did something
