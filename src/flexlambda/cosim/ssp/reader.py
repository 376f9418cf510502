"""Read SSP 1.0 system structures (.ssd, .ssp archives) and parameter sets (.ssv).

Every problem with the input becomes a ``UserError`` with one line that names
the file and the element, so the command line can print it as it is. The
files are parsed with the standard library (expat into ElementTree elements
that know their lines), so that a run imports no lxml.
"""
from __future__ import annotations

import tempfile
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path
from typing import Callable
from urllib.parse import unquote, urlparse
from xml.parsers import expat

from ..errors import UserError
from ..extraction import ArchiveError, extract_archive
from ..units import BASE_UNITS
from ..value_types import typed
from .model import (ComponentSpec, Connection, Connector, DefaultExperiment, LinearTransformation,
                    ParameterBinding, ParameterValue, SystemStructure, Unit)

SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSV = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
NS = {"ssc": SSC, "ssd": SSD, "ssv": SSV}

TYPE_NAMES = ("Real", "Integer", "Boolean", "String", "Enumeration", "Binary")
CONNECTOR_KINDS = ("input", "output", "inout", "parameter", "calculatedParameter")


def _local(element) -> str:
    return element.tag.rpartition("}")[2]  # the tag is "{namespace}name"


def _describe(element) -> str:
    name = element.get("name")
    return f"<{_local(element)}{f' name={name!r}' if name else ''}> (line {element.sourceline})"


class _Element(ET.Element):
    """An ElementTree element that knows the line it starts on, which the one-line errors name."""

    __slots__ = ("sourceline",)


def parse_xml(path: Path, what: str):
    """The root element of an XML file, its elements with their lines: the standard library's expat
    building ElementTree elements (elements and attributes only: the SSP files carry nothing else)."""
    if not path.is_file():
        raise UserError(f"{path}: {what} not found")
    parser = expat.ParserCreate(namespace_separator="}")  # names as "namespace}name"
    builder = ET.TreeBuilder(element_factory=_Element)

    def start(tag: str, attributes: dict) -> None:
        if "}" in "".join(attributes):  # a namespaced attribute (none in SSP's own), named as ElementTree does
            attributes = {"{" + k if "}" in k else k: v for k, v in attributes.items()}
        builder.start("{" + tag if "}" in tag else tag, attributes).sourceline = parser.CurrentLineNumber

    parser.StartElementHandler = start
    parser.EndElementHandler = builder.end
    try:
        with open(path, "rb") as file:
            parser.ParseFile(file)
    except expat.ExpatError as exc:
        raise UserError(f"{path}: malformed XML: {exc}") from None
    except OSError as exc:
        raise UserError(f"{path}: cannot read {what}: {exc.strerror or exc}") from None
    return builder.close()


def _float(path: Path, element, attribute: str, default: float | None = None) -> float | None:
    text = element.get(attribute)
    if text is None:
        return default
    try:
        return float(text)
    except ValueError:
        raise UserError(f"{path}: {_describe(element)}: {attribute}={text!r} is not a number") from None


# -- parameter sets (.ssv) --------------------------------------------------

def _parameter_value(path: Path, parameter) -> ParameterValue:
    name = parameter.get("name")
    if not name:
        raise UserError(f"{path}: {_describe(parameter)}: parameter without a name")
    elements = [child for child in parameter if _local(child) in TYPE_NAMES]
    if len(elements) != 1:
        raise UserError(f"{path}: parameter {name!r} (line {parameter.sourceline}): "
                        f"expected one of {', '.join(TYPE_NAMES)} as its value element")
    element = elements[0]
    kind = _local(element)
    text = element.get("value")
    if text is None and kind != "Binary":
        raise UserError(f"{path}: parameter {name!r} (line {element.sourceline}): <{kind}> has no value")
    if kind == "Binary":
        raise UserError(f"{path}: parameter {name!r}: Binary parameter values are not supported")
    try:
        # an enumeration's value in an .ssv is the name of its item
        value = text if kind == "Enumeration" else typed(kind, text)
    except ValueError:
        raise UserError(f"{path}: parameter {name!r} (line {element.sourceline}): "
                        f"value {text!r} is not a valid {kind}") from None
    return ParameterValue(name=name, type=kind, value=value, unit=element.get("unit"))


def _parameter_set(path: Path, root) -> dict[str, ParameterValue]:
    if root.tag != f"{{{SSV}}}ParameterSet":
        raise UserError(f"{path}: {_describe(root)}: expected an ssv:ParameterSet "
                        f"(namespace {SSV})")
    values: dict[str, ParameterValue] = {}
    for parameter in root.iterfind("ssv:Parameters/ssv:Parameter", NS):
        value = _parameter_value(path, parameter)
        values[value.name] = value
    return values


def read_parameter_set(path: str | Path) -> dict[str, ParameterValue]:
    """The parameters of an .ssv file: name -> ParameterValue (a later duplicate wins)."""
    path = Path(path)
    return _parameter_set(path, parse_xml(path, "parameter set"))


def read_parameter_units(path: str | Path) -> dict[str, Unit]:
    """The units an .ssv file defines (its parameters may use them)."""
    path = Path(path)
    return _units_in(path, parse_xml(path, "parameter set"))


def _units_in(path: Path, root) -> dict[str, Unit]:
    units = {}
    for unit in root.iterfind(".//ssc:Unit", NS):
        base = unit.find("ssc:BaseUnit", NS)
        if base is None:
            raise UserError(f"{path}: {_describe(unit)}: unit without a BaseUnit")
        exponents = []
        for symbol in BASE_UNITS:
            text = base.get(symbol)
            if text not in (None, "0"):
                try:
                    exponents.append((symbol, int(text)))
                except ValueError:
                    raise UserError(f"{path}: {_describe(unit)}: exponent {symbol}={text!r} is not an integer") from None
        units[unit.get("name")] = Unit(name=unit.get("name"), exponents=tuple(exponents),
                                       factor=_float(path, base, "factor", 1.0),
                                       offset=_float(path, base, "offset", 0.0))
    return units


# -- system structure (.ssd) ------------------------------------------------

def _resolve_source(base_dir: Path, source: str) -> str:
    """A file path relative to the SSD (or a file: URI) resolved; any other URI kept verbatim."""
    parsed = urlparse(source)
    if parsed.scheme == "file":
        return str(Path(unquote(parsed.path)))
    if parsed.scheme and len(parsed.scheme) > 1:  # not a Windows drive letter
        return source
    return str((base_dir / unquote(source)).resolve())


def _connectors(path: Path, owner) -> dict[str, Connector]:
    connectors = {}
    for connector in owner.iterfind("ssd:Connectors/ssd:Connector", NS):
        name = connector.get("name")
        kind = connector.get("kind")
        if not name or kind not in CONNECTOR_KINDS:
            raise UserError(f"{path}: {_describe(connector)}: needs a name and a kind out of "
                            f"{', '.join(CONNECTOR_KINDS)} (got kind={kind!r})")
        type_name = unit = None
        for child in connector:
            if child.tag.startswith(f"{{{SSC}}}") and _local(child) in TYPE_NAMES:
                type_name, unit = _local(child), child.get("unit")
        connectors[name] = Connector(name=name, kind=kind, type=type_name, unit=unit)
    return connectors


def _bindings(path: Path, base_dir: Path, owner, units: dict[str, Unit],
              read: dict[Path, tuple[dict, dict]]) -> list[ParameterBinding]:
    """The owner's parameter bindings; ``read``: the .ssv files read so far (path -> values, units), each
    read once however many components bind it."""
    bindings = []
    for binding in owner.iterfind("ssd:ParameterBindings/ssd:ParameterBinding", NS):
        if binding.find("ssd:ParameterMapping", NS) is not None:
            raise UserError(f"{path}: {_describe(binding)}: ParameterMapping is not supported; "
                            "name the parameters as the FMU does")
        prefix = binding.get("prefix", "")
        source = binding.get("source")
        if source:
            ssv_path = Path(_resolve_source(base_dir, source))
            if ssv_path not in read:
                root = parse_xml(ssv_path, f"parameter set (referenced at line {binding.sourceline} of {path})")
                read[ssv_path] = _parameter_set(ssv_path, root), _units_in(ssv_path, root)
            values, set_units = read[ssv_path]
            units.update({k: v for k, v in set_units.items() if k not in units})
            bindings.append(ParameterBinding(source=ssv_path, prefix=prefix, values=dict(values)))
        else:
            inline = binding.find("ssd:ParameterValues/ssv:ParameterSet", NS)
            if inline is None:
                raise UserError(f"{path}: {_describe(binding)}: neither a source nor inline ParameterValues")
            bindings.append(ParameterBinding(source=None, prefix=prefix, values=_parameter_set(path, inline)))
    return bindings


def _read_ssd(ssd_path: Path) -> SystemStructure:
    root = parse_xml(ssd_path, "system structure")
    if root.tag != f"{{{SSD}}}SystemStructureDescription":
        raise UserError(f"{ssd_path}: {_describe(root)}: expected an ssd:SystemStructureDescription "
                        f"(namespace {SSD})")
    system = root.find("ssd:System", NS)
    if system is None:
        raise UserError(f"{ssd_path}: <SystemStructureDescription>: no <System> element")
    base_dir = ssd_path.parent.resolve()
    units = _units_in(ssd_path, root)

    components: dict[str, ComponentSpec] = {}
    read: dict[Path, tuple[dict, dict]] = {}
    elements = system.find("ssd:Elements", NS)
    for element in (elements if elements is not None else []):
        if _local(element) != "Component":
            raise UserError(f"{ssd_path}: {_describe(element)}: only Component elements are supported "
                            "(nested systems and signal dictionaries are not)")
        name, source = element.get("name"), element.get("source")
        if not name or not source:
            raise UserError(f"{ssd_path}: {_describe(element)}: a component needs a name and a source")
        if name in components:
            raise UserError(f"{ssd_path}: {_describe(element)}: a second component named {name!r}")
        components[name] = ComponentSpec(
            name=name, source=_resolve_source(base_dir, source), type=element.get("type"),
            connectors=_connectors(ssd_path, element),
            parameter_bindings=_bindings(ssd_path, base_dir, element, units, read))

    system_connectors = _connectors(ssd_path, system)
    connections = []
    for connection in system.iterfind("ssd:Connections/ssd:Connection", NS):
        ends = []
        for side in ("start", "end"):
            element_name = connection.get(f"{side}Element", "")
            connector_name = connection.get(f"{side}Connector")
            if element_name:
                if element_name not in components:
                    raise UserError(f"{ssd_path}: connection at line {connection.sourceline}: "
                                    f"unknown {side}Element {element_name!r}")
                known = components[element_name].connectors
                where = f"component {element_name!r}"
            else:
                known, where = system_connectors, "the system"
            if connector_name not in known:
                raise UserError(f"{ssd_path}: connection at line {connection.sourceline}: "
                                f"{where} has no connector {connector_name!r}")
            ends.append((element_name, connector_name, known[connector_name].unit))
        transformation = None
        linear = connection.find("ssc:LinearTransformation", NS)
        if linear is not None:
            transformation = LinearTransformation(factor=_float(ssd_path, linear, "factor", 1.0),
                                                  offset=_float(ssd_path, linear, "offset", 0.0))
        for other in ("BooleanMappingTransformation", "IntegerMappingTransformation",
                      "EnumerationMappingTransformation"):
            if connection.find(f"ssc:{other}", NS) is not None:
                raise UserError(f"{ssd_path}: connection at line {connection.sourceline}: {other} is not supported")
        connections.append(Connection(
            start_element=ends[0][0], start_connector=ends[0][1],
            end_element=ends[1][0], end_connector=ends[1][1], transformation=transformation,
            start_unit=ends[0][2], end_unit=ends[1][2],
            suppress_unit_conversion=connection.get("suppressUnitConversion", "false") in ("true", "1")))

    experiment = DefaultExperiment()
    default = root.find("ssd:DefaultExperiment", NS)
    if default is not None:
        experiment = DefaultExperiment(start_time=_float(ssd_path, default, "startTime"),
                                       stop_time=_float(ssd_path, default, "stopTime"))
    system_bindings = _bindings(ssd_path, base_dir, system, units, read)
    return SystemStructure(name=system.get("name") or root.get("name") or ssd_path.stem,
                           components=components, connections=connections,
                           parameter_bindings=system_bindings, units=units,
                           default_experiment=experiment, base_dir=base_dir,
                           system_connectors=system_connectors, ssd_path=ssd_path)


def _top_ssd(archive: Path, folder: Path) -> Path:
    ssd = folder / "SystemStructure.ssd"
    if not ssd.is_file():
        raise UserError(f"{archive}: the archive has no SystemStructure.ssd at its top level")
    return ssd


def read_system(path: str | Path, kept_copy: Callable[[Path], str | None] | None = None) -> SystemStructure:
    """Read a directory holding SystemStructure.ssd (or a single .ssd), an .ssd file or an .ssp archive.

    An archive is extracted to a temporary directory that lives as long as the
    returned object (``close()`` or a ``with`` block removes it earlier), unless
    ``kept_copy(archive)`` names a checked copy of it unpacked already, which is
    read instead (and left as it is).
    """
    path = Path(path)
    if path.is_dir():
        ssd = path / "SystemStructure.ssd"
        others = sorted(path.glob("*.ssd"))
        if not ssd.is_file() and len(others) == 1:  # e.g. a source folder holding only LambdaRobot.ssd
            ssd = others[0]
        return _read_ssd(ssd)
    if not path.exists():
        raise UserError(f"{path}: no such SSP, SSD or directory")
    if zipfile.is_zipfile(path):
        try:
            folder = kept_copy(path) if kept_copy is not None else None
        except ArchiveError as exc:
            raise UserError(str(exc)) from None
        if folder is not None:
            return _read_ssd(_top_ssd(path, Path(folder)))
        tempdir = tempfile.TemporaryDirectory(prefix="flexlambda-ssp-")
        try:
            try:  # sizes, names and integrity checked before and while unpacking (cosim/extraction.py)
                extract_archive(path, tempdir.name)
            except ArchiveError as exc:
                raise UserError(str(exc)) from None
            system = _read_ssd(_top_ssd(path, Path(tempdir.name)))
        except BaseException:
            tempdir.cleanup()
            raise
        system._tempdir = tempdir
        return system
    return _read_ssd(path)
