"""``flexlambda validate``: FMUs, SSD/SSV schemas and system semantics; one line per finding."""
import shutil
import zipfile

import pytest

from flexlambda.cosim.command_line import main
from flexlambda.cosim.fmu.checks import check_path
from flexlambda.cosim.fmu.ssp_pack import pack_ssp
from fmu_helpers import edited_model_description


SSD = """<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" version="1.0" name="Toys">
  <ssd:System name="toys">
    <ssd:Elements>
      <ssd:Component name="a" source="{a}" type="application/x-fmu-sharedlibrary">
        <ssd:Connectors>
          <ssd:Connector name="u" kind="input"><ssc:Real unit="N"/></ssd:Connector>
          <ssd:Connector name="yu" kind="output"><ssc:Real unit="N"/></ssd:Connector>
          <ssd:Connector name="y" kind="output"><ssc:Real unit="N.s"/></ssd:Connector>
        </ssd:Connectors>
        <ssd:ParameterBindings>
          <ssd:ParameterBinding source="{ssv}"/>
        </ssd:ParameterBindings>
      </ssd:Component>
      <ssd:Component name="b" source="{b}" type="application/x-fmu-sharedlibrary">
        <ssd:Connectors>
          <ssd:Connector name="{b_input}" kind="input"><ssc:Real unit="N"/></ssd:Connector>
        </ssd:Connectors>
      </ssd:Component>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="a" startConnector="{a_output}" endElement="b" endConnector="{b_input}"/>
    </ssd:Connections>
  </ssd:System>
  <ssd:Units>
    <ssc:Unit name="N"><ssc:BaseUnit kg="1" m="1" s="-2"/></ssc:Unit>
    <ssc:Unit name="N.s"><ssc:BaseUnit kg="1" m="1" s="-1"/></ssc:Unit>
  </ssd:Units>
</ssd:SystemStructureDescription>
"""

SSV = """<?xml version="1.0" encoding="UTF-8"?>
<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="1.0" name="p">
  <ssv:Parameters>
    <ssv:Parameter name="gain"><ssv:{type} value="{value}"/></ssv:Parameter>
  </ssv:Parameters>
</ssv:ParameterSet>
"""


def _system(tmp_path, fmu, a=None, b=None, a_output="yu", b_input="u", ssv_type="Real", ssv_value="3.0"):
    (tmp_path / "p.ssv").write_text(SSV.format(type=ssv_type, value=ssv_value))
    ssd = tmp_path / "SystemStructure.ssd"
    ssd.write_text(SSD.format(a=a or fmu, b=b or fmu, ssv="p.ssv", a_output=a_output, b_input=b_input))
    return ssd


def test_a_good_system_and_its_archive_have_no_problems(tmp_path, integrator_fmu, capsys):
    ssd = _system(tmp_path, integrator_fmu)
    assert check_path(tmp_path) == []
    ssp = pack_ssp(ssd, {"a": integrator_fmu, "b": integrator_fmu}, [tmp_path / "p.ssv"], tmp_path / "toys.ssp")
    names = zipfile.ZipFile(ssp).namelist()
    assert sorted(names) == ["SystemStructure.ssd", "resources/Integrator.fmu", "resources/p.ssv"]
    assert b'source="resources/Integrator.fmu"' in zipfile.ZipFile(ssp).read("SystemStructure.ssd")
    assert main(["validate", str(ssp), str(integrator_fmu)]) == 0
    assert capsys.readouterr().out.strip() == "no problems"


def _one_finding(path, expected):
    findings = check_path(path)
    assert findings, "expected a finding"
    assert any(expected in f for f in findings), findings
    assert all("\n" not in f for f in findings)
    return findings


def test_missing_fmu(tmp_path, integrator_fmu):
    _one_finding(_system(tmp_path, integrator_fmu, b=tmp_path / "Gone.fmu").parent, "Gone.fmu: no such FMU")


def test_connector_naming_a_variable_the_fmu_lacks(tmp_path, integrator_fmu):
    findings = _one_finding(_system(tmp_path, integrator_fmu, b_input="force").parent,
                            "component 'b' (")
    assert any("no input 'force'" in f for f in findings)
    assert any("has no variable 'force'" in f for f in findings)


def test_connection_naming_a_missing_connector(tmp_path, integrator_fmu):
    _one_finding(_system(tmp_path, integrator_fmu, a_output="nothing").parent, "has no connector 'nothing'")


def test_incompatible_units(tmp_path, integrator_fmu):
    ssd = _system(tmp_path, integrator_fmu, a_output="y")
    _one_finding(ssd.parent, "unit 'N.s' cannot be converted to 'N'")


def test_connection_that_starts_at_an_input(tmp_path, integrator_fmu):
    ssd = _system(tmp_path, integrator_fmu, a_output="u")
    _one_finding(ssd.parent, "a.u is a input, but the start of a connection must be an output")


@pytest.mark.parametrize("ssv_type, value, expected", [
    ("String", "fast", "the set gives a String, the FMU's variable is a Real"),
    ("Real", "fast", "value 'fast' is not a valid Real"),
])
def test_parameter_set_with_a_wrong_type(tmp_path, integrator_fmu, ssv_type, value, expected):
    _one_finding(_system(tmp_path, integrator_fmu, ssv_type=ssv_type, ssv_value=value).parent, expected)


def test_parameter_binding_naming_no_parameter(tmp_path, integrator_fmu):
    _system(tmp_path, integrator_fmu)
    (tmp_path / "p.ssv").write_text(SSV.format(type="Real", value="1").replace('name="gain"', 'name="gian"'))
    _one_finding(tmp_path, "parameter a.gian: the FMU of 'a' has no such variable")


def test_schema_violation(tmp_path, integrator_fmu):
    ssd = _system(tmp_path, integrator_fmu)
    ssd.write_text(ssd.read_text().replace('kind="input"', 'kind="sideways"', 1))
    findings = check_path(ssd)
    assert any("schema:" in f and "sideways" in f for f in findings), findings


def test_broken_fmu_zip(tmp_path, integrator_fmu, capsys):
    broken = tmp_path / "Broken.fmu"
    broken.write_bytes(integrator_fmu.read_bytes()[:5000])
    assert main(["validate", str(broken)]) == 1
    out = capsys.readouterr().out.strip().splitlines()
    assert out == [f"{broken}: not an FMU (not a zip archive)"]


def test_model_structure_index_pointing_nowhere(tmp_path, integrator_fmu):
    bad = edited_model_description(integrator_fmu, tmp_path / "Bad.fmu",
                                   b'<Unknown index="4" dependencies="1"/>', b'<Unknown index="42"/>')
    _one_finding(bad, "ModelStructure/Outputs refers to variable index '42', but there are 5 variables")


def test_ssp_with_a_missing_resource(tmp_path, integrator_fmu):
    ssd = _system(tmp_path, integrator_fmu)
    ssp = pack_ssp(ssd, {"a": integrator_fmu, "b": integrator_fmu}, [tmp_path / "p.ssv"], tmp_path / "toys.ssp")
    stripped = tmp_path / "stripped.ssp"
    with zipfile.ZipFile(ssp) as zin, zipfile.ZipFile(stripped, "w") as zout:
        for info in zin.infolist():
            if not info.filename.endswith(".fmu"):
                zout.writestr(info, zin.read(info))
    _one_finding(stripped, "no such FMU")


def test_pack_refuses_a_component_without_fmu(tmp_path, integrator_fmu):
    from flexlambda.cosim.errors import UserError

    ssd = _system(tmp_path, integrator_fmu)
    with pytest.raises(UserError, match="no FMU given for the component"):
        pack_ssp(ssd, {"a": integrator_fmu}, [tmp_path / "p.ssv"], tmp_path / "toys.ssp")


def test_directory_of_fmus(tmp_path, integrator_fmu):
    shutil.copy(integrator_fmu, tmp_path)
    assert check_path(tmp_path) == []
