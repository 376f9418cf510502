"""The checks behind ``flexlambda validate``: FMUs, SSD/SSV schemas, and the semantics of a system.

Each check returns findings, one line each, naming the file and what is
wrong; an empty list means no problems.
"""
from __future__ import annotations

import zipfile
from pathlib import Path

from lxml import etree

from ..errors import UserError
from ..master.compatibility import connection_end_mismatch, connector_mismatches, system_end_mismatch, unsettable
from ..extraction import ArchiveError, check_archive
from ..ssp.model import Connection, SystemStructure
from ..ssp.reader import read_system
from ..units import conversion, units_of
from ..value_types import fmi2_type

_SCHEMAS = {
    "SystemStructureDescription": "SystemStructureDescription.xsd",
    "ParameterSet": "SystemStructureParameterValues.xsd",
}
_schema_cache: dict[str, etree.XMLSchema] = {}


def _schema(filename: str) -> etree.XMLSchema:
    if filename not in _schema_cache:
        import fmpy

        _schema_cache[filename] = etree.XMLSchema(file=str(Path(fmpy.__file__).parent / "ssp" / "schema" / filename))
    return _schema_cache[filename]


def check_fmu(path: str | Path) -> list[str]:
    """fmpy's validation of one FMU, plus whether it opens at all."""
    from fmpy.validation import validate_fmu

    path = Path(path)
    if not path.is_file():
        return [f"{path}: no such FMU"]
    if not zipfile.is_zipfile(path):
        return [f"{path}: not an FMU (not a zip archive)"]
    try:
        check_archive(path)
    except ArchiveError as exc:
        return [str(exc)]
    try:
        with zipfile.ZipFile(path) as archive:
            bad = archive.testzip()
            if bad is not None:
                return [f"{path}: broken archive member {bad}"]
            if "modelDescription.xml" not in archive.namelist():
                return [f"{path}: no modelDescription.xml in the archive"]
            dangling = _dangling_indices(archive.read("modelDescription.xml"))
    except (zipfile.BadZipFile, OSError, EOFError) as exc:
        return [f"{path}: broken archive: {exc}"]
    if dangling:
        # fmpy would only say "list index out of range"
        return [f"{path}: {finding}" for finding in dangling]
    return [f"{path}: {' '.join(problem.split())}" for problem in validate_fmu(str(path))]


def _dangling_indices(xml: bytes) -> list[str]:
    """ModelStructure entries whose index or dependencies name no variable."""
    try:
        root = etree.fromstring(xml)
    except etree.XMLSyntaxError as exc:
        return [f"modelDescription.xml is not well-formed XML: {exc}"]
    variables = root.find("ModelVariables")
    count = len(variables) if variables is not None else 0
    findings = []
    for unknown in root.iterfind("ModelStructure/*/Unknown"):
        listed = [unknown.get("index", "")] + unknown.get("dependencies", "").split()
        for text in listed:
            if not text.isdigit() or not 1 <= int(text) <= count:
                findings.append(f"modelDescription.xml line {unknown.sourceline}: ModelStructure/"
                                f"{unknown.getparent().tag} refers to variable index {text!r}, "
                                f"but there are {count} variables")
    return findings


def check_schema(path: str | Path) -> list[str]:
    """An .ssd or .ssv against the SSP 1.0 schema fmpy ships."""
    path = Path(path)
    try:
        root = etree.parse(str(path)).getroot()
    except (OSError, etree.XMLSyntaxError) as exc:
        return [f"{path}: not readable XML: {exc}"]
    kind = etree.QName(root).localname
    if kind not in _SCHEMAS:
        return [f"{path}: <{kind}> is neither an SSD nor an SSV root element"]
    schema = _schema(_SCHEMAS[kind])
    if schema.validate(root):
        return []
    return [f"{path}:{error.line}: schema: {error.message}" for error in schema.error_log]


class _Component:
    """One component's FMU as the semantic checks need it."""

    def __init__(self, name: str, description):
        self.name = name
        self.variables = {v.name: v for v in description.modelVariables}
        self.units = {u.name: u for u in description.unitDefinitions}


def _load_components(system: SystemStructure, findings: list[str]) -> dict[str, _Component]:
    from fmpy import read_model_description

    loaded = {}
    for name, spec in system.components.items():
        if spec.is_remote:
            continue
        source = Path(spec.source)
        problems = check_fmu(source)
        findings += [f"component {name!r}: {p}" for p in problems]
        if not source.is_file() or not zipfile.is_zipfile(source):
            continue
        try:
            loaded[name] = _Component(name, read_model_description(str(source), validate=False))
        except Exception as exc:
            findings.append(f"component {name!r}: {source}: cannot read modelDescription.xml: {exc}")
    return loaded


def _end(system: SystemStructure, components: dict[str, _Component], connection: Connection, side: str,
         findings: list[str]):
    element = getattr(connection, f"{side}_element")
    connector = getattr(connection, f"{side}_connector")
    where = f"connection {connection.start} -> {connection.end}"
    if not element:
        declared = system.system_connectors[connector]
        problem = system_end_mismatch(declared, side)
        if problem:
            findings.append(f"{where}: {problem}")
        return declared.type, getattr(connection, f"{side}_unit"), {}
    if element not in components:
        return None  # its FMU is missing or unreadable: reported already
    component = components[element]
    variable = component.variables.get(connector)
    if variable is None:
        findings.append(f"{where}: the FMU of {element!r} has no variable {connector!r}")
        return None
    problem = connection_end_mismatch(f"{element}.{connector}", variable, side)
    if problem:
        findings.append(f"{where}: {problem}")
    return fmi2_type(variable.type), getattr(connection, f"{side}_unit") or variable.unit, component.units


def check_system_semantics(system: SystemStructure) -> list[str]:
    findings: list[str] = []
    components = _load_components(system, findings)

    for name, spec in system.components.items():
        if name not in components:
            continue
        variables = components[name].variables
        for connector in spec.connectors.values():
            for problem in connector_mismatches(connector, variables.get(connector.name)):
                findings.append(f"component {name!r} ({spec.source}): {problem}")

    connected_inputs = set()
    for connection in system.connections:
        start = _end(system, components, connection, "start", findings)
        end = _end(system, components, connection, "end", findings)
        if connection.end_element:
            connected_inputs.add((connection.end_element, connection.end_connector))
        if start is None or end is None:
            continue
        (start_type, start_unit, start_units), (end_type, end_unit, end_units) = start, end
        where = f"connection {connection.start} -> {connection.end}"
        if start_type and end_type and start_type != end_type:
            findings.append(f"{where}: joins a {start_type} to a {end_type}")
        if start_unit and end_unit and start_unit != end_unit and not connection.suppress_unit_conversion:
            try:
                conversion(start_unit, end_unit, units_of(system.units, [*start_units.values(), *end_units.values()]),
                           where)
            except UserError:
                findings.append(f"{where}: unit {start_unit!r} cannot be converted to {end_unit!r}")

    bound: dict[str, set[str]] = {name: set() for name in system.components}
    for binding in system.parameter_bindings:
        for full_name, value in binding.named_values().items():
            element, _, variable = full_name.partition(".")
            if element not in system.components:
                findings.append(f"{binding.source or 'inline binding'}: parameter {full_name!r} names no component")
                continue
            bound[element].add(variable)
            _check_value(components.get(element), element, variable, value, binding.source, findings)
    for name, spec in system.components.items():
        for binding in spec.parameter_bindings:
            for variable, value in binding.named_values().items():
                bound[name].add(variable)
                _check_value(components.get(name), name, variable, value, binding.source, findings)

    for name, component in components.items():
        for variable in component.variables.values():
            if variable.causality == "input" and (name, variable.name) not in connected_inputs \
                    and variable.start is None and variable.name not in bound[name]:
                findings.append(f"component {name!r}: input {variable.name!r} is not connected and has no start value")
    return findings


def _check_value(component: _Component | None, element: str, name: str, value, source, findings: list[str]):
    if component is None:
        return
    where = f"{source or 'inline binding'}: parameter {element}.{name}"
    variable = component.variables.get(name)
    if variable is None:
        findings.append(f"{where}: the FMU of {element!r} has no such variable")
        return
    problem = unsettable(variable)
    if problem:
        findings.append(f"{where}: {problem}")
    if value.type != fmi2_type(variable.type):
        findings.append(f"{where}: the set gives a {value.type}, the FMU's variable is a {fmi2_type(variable.type)}")


def check_path(path: str | Path) -> list[str]:
    """Every finding for an .fmu, an .ssp archive, an .ssd/.ssv file, or a directory."""
    path = Path(path)
    if not path.exists():
        return [f"{path}: no such file or directory"]
    if path.suffix == ".fmu":
        return check_fmu(path)
    if path.suffix == ".ssv":
        findings = check_schema(path)
        if not findings:
            from ..ssp.reader import read_parameter_set

            try:
                read_parameter_set(path)
            except UserError as exc:
                findings.append(str(exc))
        return findings
    if path.is_dir() and not list(path.glob("*.ssd")):
        fmus = sorted(path.glob("*.fmu"))
        if not fmus:
            return [f"{path}: neither an SSD nor FMUs to check"]
        return [finding for fmu in fmus for finding in check_fmu(fmu)]
    return _check_system(path)


def _ssd_schema_findings(path: Path) -> list[str]:
    """The schema check of the SSD itself, before the reader (which stops at the first problem) runs."""
    if path.is_dir():
        candidates = [path / "SystemStructure.ssd"] if (path / "SystemStructure.ssd").is_file() \
            else sorted(path.glob("*.ssd"))
        return check_schema(candidates[0]) if len(candidates) == 1 else []
    if zipfile.is_zipfile(path):
        try:
            check_archive(path)
        except ArchiveError:
            return []  # read_system refuses it next, with the reason
        with zipfile.ZipFile(path) as archive:
            if "SystemStructure.ssd" not in archive.namelist():
                return []
            data = archive.read("SystemStructure.ssd")
        try:
            root = etree.fromstring(data)
        except etree.XMLSyntaxError as exc:
            return [f"{path}!/SystemStructure.ssd: not readable XML: {exc}"]
        schema = _schema(_SCHEMAS["SystemStructureDescription"])
        if schema.validate(root):
            return []
        return [f"{path}!/SystemStructure.ssd:{e.line}: schema: {e.message}" for e in schema.error_log]
    return check_schema(path)


def _check_system(path: Path) -> list[str]:
    if path.is_file() and path.suffix == ".ssp" and not zipfile.is_zipfile(path):
        return [f"{path}: not an SSP archive (not a zip file)"]
    try:
        findings = _ssd_schema_findings(path)
        system = read_system(path)
    except UserError as exc:
        return findings + [str(exc)]
    except (zipfile.BadZipFile, OSError, EOFError) as exc:
        return [f"{path}: broken archive: {exc}"]
    with system:
        ssv_files = sorted({b.source for spec in system.components.values() for b in spec.parameter_bindings
                            if b.source is not None} | {b.source for b in system.parameter_bindings
                                                        if b.source is not None})
        ssv_files += [p for p in sorted(system.base_dir.glob("resources/*.ssv")) if p not in ssv_files]
        for ssv in ssv_files:
            findings += check_schema(ssv)
        findings += check_system_semantics(system)
        # Report files inside a temporary extraction by their place in the archive.
        if system._tempdir is not None:
            findings = [f.replace(str(system.base_dir) + "/", f"{path}!/") for f in findings]
    return findings
