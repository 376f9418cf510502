"""The SSP reader: directories, .ssd files, .ssp archives, .ssv files, and one-line errors."""
import zipfile
from pathlib import Path

import pytest

from flexlambda.cosim.errors import UserError
from flexlambda.cosim.ssp import LinearTransformation, read_parameter_set, read_system

HEADER = ('<ssd:SystemStructureDescription xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
          'xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
          'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="1.0" name="demo">')

SSD = HEADER + """
  <ssd:System name="demo">
    <ssd:Connectors>
      <ssd:Connector name="F_ext" kind="input"><ssc:Real unit="N"/></ssd:Connector>
    </ssd:Connectors>
    <ssd:ParameterBindings>
      <ssd:ParameterBinding source="system.ssv"/>
    </ssd:ParameterBindings>
    <ssd:Elements>
      <ssd:Component name="mass" source="resources/mass.fmu" type="application/x-fmu-sharedlibrary">
        <ssd:Connectors>
          <ssd:Connector name="F" kind="input"><ssc:Real unit="N"/></ssd:Connector>
          <ssd:Connector name="x" kind="output"><ssc:Real unit="mm"/></ssd:Connector>
          <ssd:Connector name="m" kind="parameter"/>
        </ssd:Connectors>
        <ssd:ParameterBindings>
          <ssd:ParameterBinding>
            <ssd:ParameterValues>
              <ssv:ParameterSet version="1.0" name="inline">
                <ssv:Parameters>
                  <ssv:Parameter name="m"><ssv:Real value="2.5" unit="kg"/></ssv:Parameter>
                </ssv:Parameters>
              </ssv:ParameterSet>
            </ssd:ParameterValues>
          </ssd:ParameterBinding>
        </ssd:ParameterBindings>
      </ssd:Component>
      <ssd:Component name="hw" source="remote://localhost:5555">
        <ssd:Connectors>
          <ssd:Connector name="x" kind="input"><ssc:Real unit="m"/></ssd:Connector>
          <ssd:Connector name="F" kind="output"><ssc:Real unit="N"/></ssd:Connector>
        </ssd:Connectors>
      </ssd:Component>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="mass" startConnector="x" endElement="hw" endConnector="x"/>
      <ssd:Connection startElement="hw" startConnector="F" endElement="mass" endConnector="F">
        <ssc:LinearTransformation factor="-1" offset="0.5"/>
      </ssd:Connection>
      <ssd:Connection startElement="" startConnector="F_ext" endElement="mass" endConnector="F"/>
    </ssd:Connections>
  </ssd:System>
  <ssd:Units>
    <ssc:Unit name="mm"><ssc:BaseUnit m="1" factor="0.001"/></ssc:Unit>
    <ssc:Unit name="m"><ssc:BaseUnit m="1"/></ssc:Unit>
  </ssd:Units>
  <ssd:DefaultExperiment startTime="0" stopTime="2"/>
</ssd:SystemStructureDescription>
"""

SSV = """<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="1.0" name="p">
  <ssv:Parameters>
    <ssv:Parameter name="mass.m"><ssv:Real value="3"/></ssv:Parameter>
    <ssv:Parameter name="mass.on"><ssv:Boolean value="true"/></ssv:Parameter>
    <ssv:Parameter name="hw.mode"><ssv:String value="fast"/></ssv:Parameter>
    <ssv:Parameter name="hw.n"><ssv:Integer value="4"/></ssv:Parameter>
  </ssv:Parameters>
</ssv:ParameterSet>
"""


@pytest.fixture
def system_dir(tmp_path):
    (tmp_path / "SystemStructure.ssd").write_text(SSD)
    (tmp_path / "system.ssv").write_text(SSV)
    return tmp_path


def check_demo(system, base_dir):
    assert system.name == "demo"
    assert list(system.components) == ["mass", "hw"]
    mass = system.components["mass"]
    assert Path(mass.source) == (base_dir / "resources" / "mass.fmu").resolve()
    assert mass.connectors["x"].unit == "mm" and mass.connectors["x"].kind == "output"
    assert mass.connectors["m"].type is None
    assert mass.parameter_bindings[0].values["m"].value == 2.5
    assert system.components["hw"].source == "remote://localhost:5555"
    assert system.components["hw"].is_remote
    first, second, third = system.connections
    assert (first.start, first.end, first.start_unit, first.end_unit) == ("mass.x", "hw.x", "mm", "m")
    assert second.transformation == LinearTransformation(-1.0, 0.5)
    assert third.start_element == "" and third.start == "F_ext"
    assert system.units["mm"].factor == 0.001 and system.units["mm"].same_dimension(system.units["m"])
    assert system.default_experiment.stop_time == 2.0
    values = system.parameter_bindings[0].named_values()
    assert values["mass.m"].value == 3.0 and values["mass.on"].value is True
    assert values["hw.mode"].value == "fast" and values["hw.n"].value == 4


def test_directory_and_ssd_file(system_dir):
    check_demo(read_system(system_dir), system_dir)
    check_demo(read_system(system_dir / "SystemStructure.ssd"), system_dir)


def test_archive_is_extracted_and_cleaned_up(system_dir, tmp_path_factory):
    archive = tmp_path_factory.mktemp("archive") / "demo.ssp"
    with zipfile.ZipFile(archive, "w") as zf:
        zf.write(system_dir / "SystemStructure.ssd", "SystemStructure.ssd")
        zf.write(system_dir / "system.ssv", "system.ssv")
    with read_system(archive) as system:
        check_demo(system, system.base_dir)
        extracted = system.base_dir
        assert (extracted / "system.ssv").is_file()
        assert system.find_resource("system.ssv") == extracted / "system.ssv"
    assert not extracted.exists()


def test_prefix_is_prepended(system_dir):
    text = SSD.replace('<ssd:ParameterBinding source="system.ssv"/>',
                       '<ssd:ParameterBinding source="comp.ssv" prefix="mass."/>')
    (system_dir / "SystemStructure.ssd").write_text(text)
    (system_dir / "comp.ssv").write_text(SSV.replace('name="mass.m"', 'name="m"'))
    values = read_system(system_dir).parameter_bindings[0].named_values()
    assert values["mass.m"].value == 3.0


def test_read_parameter_set(tmp_path):
    (tmp_path / "p.ssv").write_text(SSV)
    assert set(read_parameter_set(tmp_path / "p.ssv")) == {"mass.m", "mass.on", "hw.mode", "hw.n"}


def one_line_error(path, *fragments):
    with pytest.raises(UserError) as info:
        read_system(path)
    message = str(info.value)
    assert "\n" not in message
    for fragment in fragments:
        assert fragment in message, message
    return message


def test_missing_file(tmp_path):
    one_line_error(tmp_path / "nothing.ssp", "nothing.ssp", "no such")
    one_line_error(tmp_path, "SystemStructure.ssd", "not found")


def test_missing_parameter_file(system_dir):
    (system_dir / "system.ssv").unlink()
    one_line_error(system_dir, "system.ssv", "not found")


def test_malformed_xml(system_dir):
    (system_dir / "SystemStructure.ssd").write_text(SSD[:-40])
    one_line_error(system_dir, "SystemStructure.ssd", "malformed XML")


def test_unknown_element_in_connection(system_dir):
    (system_dir / "SystemStructure.ssd").write_text(SSD.replace('endElement="hw" endConnector="x"',
                                                                'endElement="nobody" endConnector="x"'))
    one_line_error(system_dir, "SystemStructure.ssd", "unknown endElement 'nobody'")


def test_unknown_connector_in_connection(system_dir):
    (system_dir / "SystemStructure.ssd").write_text(SSD.replace('startConnector="x"', 'startConnector="xx"'))
    one_line_error(system_dir, "SystemStructure.ssd", "component 'mass' has no connector 'xx'")


def test_wrong_value_type_in_ssv(system_dir):
    (system_dir / "system.ssv").write_text(SSV.replace('<ssv:Integer value="4"/>', '<ssv:Integer value="4.5"/>'))
    one_line_error(system_dir, "system.ssv", "'hw.n'", "not a valid Integer")
    (system_dir / "system.ssv").write_text(SSV.replace('<ssv:Real value="3"/>', '<ssv:Real value="three"/>'))
    one_line_error(system_dir, "system.ssv", "'mass.m'", "not a valid Real")


def test_wrong_namespace(system_dir):
    (system_dir / "SystemStructure.ssd").write_text(SSD.replace("SSP1/SystemStructureDescription", "SSP9/X"))
    one_line_error(system_dir, "expected an ssd:SystemStructureDescription")


LAUGHS = """<!DOCTYPE ssv:ParameterSet [
 <!ENTITY l0 "ha">""" + "".join(f'\n <!ENTITY l{i} "{f"&l{i - 1};" * 10}">' for i in range(1, 10)) + "\n]>\n"


def test_entity_expansion_bomb_is_refused_in_one_line(system_dir):
    # a billion laughs in a parameter's value: the parser stops it, it never reaches memory
    (system_dir / "system.ssv").write_text(LAUGHS + SSV.replace('value="fast"', 'value="&l9;"'))
    one_line_error(system_dir, "system.ssv", "malformed XML")


def test_external_entity_is_never_read(system_dir, tmp_path):
    secret = tmp_path / "secret.txt"
    secret.write_text("top-secret")
    doctype = f'<!DOCTYPE ssv:ParameterSet [<!ENTITY e SYSTEM "{secret.as_uri()}">]>\n'
    (system_dir / "system.ssv").write_text(doctype + SSV.replace('value="fast"', 'value="&e;"'))
    message = one_line_error(system_dir, "system.ssv", "malformed XML")
    assert "top-secret" not in message
