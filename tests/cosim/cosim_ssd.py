"""Writes small hand-written SSDs for the master's tests."""
from pathlib import Path

HEADER = ('<?xml version="1.0" encoding="UTF-8"?>\n'
          '<ssd:SystemStructureDescription xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
          'xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
          'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="1.0" name="{name}">\n')


def _connector(name, kind, unit=None):
    unit_attr = f' unit="{unit}"' if unit else ""
    return f'<ssd:Connector name="{name}" kind="{kind}"><ssc:Real{unit_attr}/></ssd:Connector>'


def _inline(values):
    params = "".join(f'<ssv:Parameter name="{k}"><ssv:Real value="{v!r}"/></ssv:Parameter>'
                     for k, v in values.items())
    return ('<ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>'
            f'<ssv:ParameterSet version="1.0" name="p"><ssv:Parameters>{params}</ssv:Parameters>'
            '</ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>')


def write_ssd(directory: Path, components: dict, connections: list, *, name="test", units="",
              stop=None, system_ssv=None) -> Path:
    """components: name -> (fmu path, [(connector, kind, unit)], {parameter: value});
    connections: (start "a.x", end "b.u"[, factor, offset])."""
    directory.mkdir(parents=True, exist_ok=True)
    parts = [HEADER.format(name=name), f'<ssd:System name="{name}">']
    if system_ssv:
        parts.append(f'<ssd:ParameterBindings><ssd:ParameterBinding source="{system_ssv}"/></ssd:ParameterBindings>')
    parts.append("<ssd:Elements>")
    for cname, (fmu, connectors, values) in components.items():
        parts.append(f'<ssd:Component name="{cname}" source="{fmu}" type="application/x-fmu-sharedlibrary">')
        parts.append("<ssd:Connectors>" + "".join(_connector(*c) for c in connectors) + "</ssd:Connectors>")
        if values:
            parts.append(_inline(values))
        parts.append("</ssd:Component>")
    parts.append("</ssd:Elements><ssd:Connections>")
    for start, end, *transform in connections:
        se, sc = start.split(".")
        ee, ec = end.split(".")
        inner = (f'<ssc:LinearTransformation factor="{transform[0]!r}" offset="{transform[1]!r}"/>'
                 if transform else "")
        parts.append(f'<ssd:Connection startElement="{se}" startConnector="{sc}" '
                     f'endElement="{ee}" endConnector="{ec}">{inner}</ssd:Connection>')
    parts.append("</ssd:Connections></ssd:System>")
    if units:
        parts.append(f"<ssd:Units>{units}</ssd:Units>")
    if stop is not None:
        parts.append(f'<ssd:DefaultExperiment startTime="0" stopTime="{stop}"/>')
    parts.append("</ssd:SystemStructureDescription>\n")
    path = directory / "SystemStructure.ssd"
    path.write_text("".join(parts))
    return path


MASS = [("F", "input", "N"), ("x", "output", "m"), ("v", "output", "m/s")]
SPRING = [("x1", "input", "m"), ("v1", "input", "m/s"), ("x2", "input", "m"), ("v2", "input", "m/s"),
          ("F1", "output", "N"), ("F2", "output", "N")]


def two_masses(directory: Path, c_fmu, k=4.0, d=0.0, x1=1.0, stop=1.0, mass_fmu=None):
    """mass1 -- spring -- mass2, unit masses, mass1 displaced by x1."""
    mass = mass_fmu or c_fmu("Mass")
    return write_ssd(directory, {
        "mass1": (mass, MASS, {"x0": x1}),
        "mass2": (mass, MASS, {}),
        "spring": (c_fmu("SpringDamper"), SPRING, {"k": k, "d": d}),
    }, [("mass1.x", "spring.x1"), ("mass1.v", "spring.v1"), ("mass2.x", "spring.x2"),
        ("mass2.v", "spring.v2"), ("spring.F1", "mass1.F"), ("spring.F2", "mass2.F")], stop=stop)
