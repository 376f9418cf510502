"""The sweep's figures name each varied parameter's quantity and unit (sweep/report.py)."""
from flexlambda.robot.parameters import project_ssp_dir
from flexlambda.robot.sweep.report import axis_label
from flexlambda.robot.sweep.system_info import inspect_system


def test_each_swept_parameter_has_its_quantity_and_unit_on_the_axis():
    info = inspect_system(project_ssp_dir() / "LambdaRobot.ssd", "combined")
    labels = {name: axis_label(name, info.unit(name))
              for name in ("plant.m_ee", "friction.Fc", "friction.sigma2", "load.A_step")}
    assert labels == {"plant.m_ee": "EE mass, plant.m_ee [kg]", "friction.Fc": "Coulomb friction force, friction.Fc [N]",
                      "friction.sigma2": "viscous friction coefficient, friction.sigma2 [N·s/m]",
                      "load.A_step": "EE force step amplitude, load.A_step [N]"}
    assert axis_label("controller.observer_tau", info.unit("controller.observer_tau")) == \
        "controller.observer_tau [s]"  # no quantity known: the name and the unit
    assert axis_label("plant.n_modes", None).endswith("[1]")
