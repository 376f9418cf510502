"""The monolithic reference and the master take the same values from the same SSP files:
one precedence order, one scenario lookup, one typing, one unit conversion."""
import re
import shutil

import pytest

from flexlambda.cosim.errors import UserError
from flexlambda.cosim.master.system import build_system
from flexlambda.cosim.ssp import read_system
from flexlambda.cosim.ssp.parameters import add_scenario
from flexlambda.robot.parameters import project_ssp_dir
from flexlambda.robot.study.system import SYSTEM_FILE, component_parameters

GRAM = '<ssc:Unit name="g"><ssc:BaseUnit kg="1" factor="0.001"/></ssc:Unit>'
SCENARIO = """<?xml version="1.0" encoding="UTF-8"?>
<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"
                  xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" version="1.0" name="units">
  <ssv:Parameters>
    <ssv:Parameter name="friction.enabled"><ssv:Boolean value="true"/></ssv:Parameter>
    <ssv:Parameter name="plant.x_ee_start"><ssv:Real value="-590.5" unit="mm"/></ssv:Parameter>
    <ssv:Parameter name="controller.m_ee"><ssv:Real value="250" unit="g"/></ssv:Parameter>
  </ssv:Parameters>
  <ssv:Units>
    <ssc:Unit name="mm"><ssc:BaseUnit m="1" factor="0.001"/></ssc:Unit>
    GRAM
  </ssv:Units>
</ssv:ParameterSet>
""".replace("GRAM", GRAM)


def _in_other_units(text: str, name: str, unit: str) -> tuple[str, float]:
    """``text`` (an .ssv) with parameter ``name`` given in ``unit`` (mm or g, a thousandth of the SI unit)."""
    pattern = rf'(name="{name}"><ssv:Real value=")([^"]*)(" unit=")[^"]*"'
    si = float(re.search(pattern, text).group(2))
    return re.sub(pattern, lambda m: f'{m.group(1)}{si * 1e3!r}{m.group(3)}{unit}"', text), si


@pytest.fixture
def system_in_other_units(tmp_path, robot_build):
    """A copy of ssp/ whose robot.ssv gives a length in mm and a mass in g, with a scenario in mm
    and g, next to the built FMUs (the SSD names them as ../build/*.fmu)."""
    folder = tmp_path / "ssp"
    shutil.copytree(project_ssp_dir(), folder)
    (tmp_path / "build").mkdir()
    for fmu in robot_build.glob("*.fmu"):
        shutil.copy(fmu, tmp_path / "build" / fmu.name)
    robot = folder / "robot.ssv"
    text, length = _in_other_units(robot.read_text(), "L1", "mm")
    text, mass = _in_other_units(text, "m_cart1", "g")
    robot.write_text(text.replace("</ssv:Units>", GRAM + "</ssv:Units>"))
    (folder / "scenario_units.ssv").write_text(SCENARIO)
    return folder, {"L1": length, "m_cart1": mass}


def test_the_reference_takes_the_values_the_master_gives_the_fmus(system_in_other_units):
    folder, si = system_in_other_units
    reference = component_parameters("units", "nlc-dob", ["controller.t_m=0.25"], ssp_dir=folder)
    with read_system(folder / SYSTEM_FILE) as spec:
        add_scenario(spec, "units")
        system = build_system(spec, params=["controller.controller=nlc-dob", "controller.t_m=0.25"])
        try:
            master = system.parameters
        finally:
            for component in system.components.values():
                component.free()
    # converted into the FMUs' SI units, the same way on both paths
    for component in ("plant", "controller"):
        assert master[component]["L1"] == reference[component]["L1"] == pytest.approx(si["L1"], rel=1e-15)
        assert master[component]["m_cart1"] == reference[component]["m_cart1"] == pytest.approx(si["m_cart1"])
    assert master["plant"]["x_ee_start"] == reference["plant"]["x_ee_start"] == pytest.approx(-0.5905)
    assert master["controller"]["m_ee"] == reference["controller"]["m_ee"] == pytest.approx(0.25)
    # the layers in the same order: bindings < scenario < --controller < --param
    assert master["friction"]["enabled"] is reference["friction"]["enabled"] is True
    assert master["controller"]["controller"] == reference["controller"]["controller"] == "nlc-dob"
    assert master["controller"]["t_m"] == reference["controller"]["t_m"] == 0.25
    # and every value the master gives an FMU is the reference's, of the same type
    for component, values in master.items():
        for name, value in values.items():
            assert reference[component][name] == value and type(reference[component][name]) is type(value), \
                f"{component}.{name}"


def test_one_scenario_lookup_for_the_reference_and_the_master(tmp_path):
    with pytest.raises(UserError, match=r"--scenario windy: no such scenario .*\(scenarios: combined, ee_force"):
        component_parameters("windy")
    folder = tmp_path / "ssp"
    shutil.copytree(project_ssp_dir(), folder)
    (folder / "scenario_friction.ssv").rename(folder / "friction_only.ssv")  # NAME.ssv is a scenario too
    assert component_parameters("friction_only", ssp_dir=folder)["load"]["enabled"] is False


def test_a_param_is_typed_by_what_the_ssd_declares():
    assert component_parameters("undisturbed", overrides=["friction.enabled=TRUE"])["friction"]["enabled"] is True
    with pytest.raises(UserError, match="'fast' is not a valid Real"):
        component_parameters("undisturbed", overrides=["plant.L1=fast"])
    with pytest.raises(UserError, match="--param plant.L9: no such parameter"):
        component_parameters("undisturbed", overrides=["plant.L9=1"])
