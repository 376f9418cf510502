"""docs/interfaces.md against the system: the port tables say what the SSD (and so the FMUs) declare.

The SSD's connectors are checked against the built FMUs by ``flexlambda
build`` and ``flexlambda validate``; this test closes the loop to the
documentation, without building anything: every input and output of the
plant, friction and load, and every output of the controller, is a row of
the page with its causality and unit, and every row names a connector. The
controller's inputs are documented by a rule (each is the plant output of
its name), which is checked here too.
"""
from __future__ import annotations

import re
from pathlib import Path

import pytest

from flexlambda.cosim.ssp.reader import read_system
from flexlambda.robot.parameters import project_ssp_dir

DOC = Path(__file__).resolve().parents[3] / "docs" / "interfaces.md"
COMPONENTS = ("plant", "friction", "load", "controller")
NO_UNIT = "—"


def documented_ports() -> dict[str, list[tuple[str, str, str | None]]]:
    """component -> [(name or family pattern, causality, unit)] from the tables of §2."""
    text = DOC.read_text(encoding="utf-8")
    section = text.split("## 2.", 1)[1].split("\n## 3.", 1)[0]
    ports: dict[str, list] = {}
    component = None
    for line in section.splitlines():
        heading = re.match(r"### (\w+) — ", line)
        if heading:
            component = heading.group(1)
            ports[component] = []
            continue
        cells = [cell.strip() for cell in line.strip().strip("|").split("|")]
        if component is None or len(cells) < 3 or not cells[0].startswith("`"):
            continue
        names = re.findall(r"`([^`]+)`", cells[0])
        unit = None if cells[2] == NO_UNIT else cells[2]
        families = {name[:-1] for name in names if name.endswith("N") and name[:-1] + "1" in names}
        for name in names:
            if name[:-1] in families and name.endswith(("N", "1")):
                continue
            ports[component].append((re.escape(name), cells[1], unit))
        for prefix in sorted(families):
            ports[component].append((re.escape(prefix) + r"[1-9][0-9]*", cells[1], unit))
    return ports


@pytest.fixture(scope="module")
def system():
    spec = read_system(project_ssp_dir() / "LambdaRobot.ssd")
    yield spec
    spec.close()


def test_the_page_documents_every_component():
    assert set(documented_ports()) == set(COMPONENTS)


@pytest.mark.parametrize("component", COMPONENTS)
def test_every_documented_port_is_a_connector_with_that_causality_and_unit(system, component):
    connectors = system.components[component].connectors
    for pattern, causality, unit in documented_ports()[component]:
        matching = [c for name, c in connectors.items() if re.fullmatch(pattern, name)]
        assert matching, f"docs/interfaces.md: {component} has no connector {pattern}"
        for connector in matching:
            assert connector.kind == causality, f"{component}.{connector.name}: {connector.kind}, documented {causality}"
            assert connector.unit == unit, f"{component}.{connector.name}: unit {connector.unit}, documented {unit}"


@pytest.mark.parametrize("component", COMPONENTS)
def test_every_input_and_output_is_documented(system, component):
    documented = documented_ports()[component]
    for connector in system.components[component].connectors.values():
        if connector.kind not in ("input", "output"):
            continue
        if component == "controller" and connector.kind == "input":
            continue  # documented by the rule of the next test
        assert any(re.fullmatch(pattern, connector.name) for pattern, _, _ in documented), \
            f"docs/interfaces.md does not list {component}.{connector.name} ({connector.kind})"


def test_each_controller_input_is_the_plant_output_of_its_name(system):
    plant = system.components["plant"].connectors
    fed = {(c.end_element, c.end_connector): (c.start_element, c.start_connector) for c in system.connections}
    inputs = [c for c in system.components["controller"].connectors.values() if c.kind == "input"]
    assert inputs
    for connector in inputs:
        assert connector.name in plant and plant[connector.name].kind == "output", connector.name
        assert plant[connector.name].unit == connector.unit, connector.name
        assert fed.get(("controller", connector.name)) == ("plant", connector.name), connector.name
