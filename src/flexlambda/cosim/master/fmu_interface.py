"""What the master reads from an FMU's modelDescription.xml, and that reading kept beside a kept copy.

``read_interface`` parses the description with fmpy. ``kept_interface`` does the
same for a copy in the extraction store (cosim/extraction.py) and keeps the
result in a file beside it, so the next process that runs the same FMU reads
that file instead of parsing XML. The copy is known by the hash of the FMU's
bytes and checked against its files before it is handed out, and the file
goes with it, so a changed FMU is parsed anew. The file carries the hash of
its own content: one cut short, edited or not ours is parsed anew, silently,
and replaced.
"""
from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import NamedTuple

from ..extraction import ArchiveError, check_archive
from ..value_types import fmi2_type
from .component import Capabilities, ComponentError, Variable

KEPT_NAME = "interface.json"  # beside a copy in the extraction store
_FORMAT = 1
# what reading a kept file raises when it is missing, not whole, or not what this module wrote
_NOT_OURS = (OSError, ValueError, KeyError, IndexError, TypeError, AttributeError)


class Header(NamedTuple):
    """What loading and instantiating the FMU takes besides its variables."""

    fmi_version: str
    guid: str
    model_identifier: str  # the co-simulation binary's


class FMUInterface(NamedTuple):
    """What the master knows of an FMU before loading it."""

    header: Header
    variables: dict[str, Variable]
    capabilities: Capabilities
    units: dict  # name -> fmpy Unit (the FMU's <UnitDefinitions>)


def read_interface(filename: str | Path, label: str | Path | None = None) -> FMUInterface:
    """The interface of an FMU file or extracted directory (fmpy's parser); ``label`` names it in the
    errors (default: ``filename``)."""
    import fmpy

    label = filename if label is None else label
    if Path(filename).is_file():  # fmpy reads modelDescription.xml whole: check the archive's sizes first
        try:
            check_archive(filename)
        except ArchiveError as exc:
            raise ComponentError(str(exc)) from None
    try:
        md = fmpy.read_model_description(str(filename), validate=False)
    except Exception as exc:  # fmpy raises plain Exceptions for unreadable archives
        raise ComponentError(f"{label}: cannot read modelDescription.xml: {exc}") from None
    if md.coSimulation is None:
        raise ComponentError(f"{label}: not a co-simulation FMU")
    fmi3 = md.fmiVersion.startswith("3")
    variables: dict[str, Variable] = {}
    for v in md.modelVariables:
        type_name = fmi2_type(v.type) if fmi3 else v.type
        unit = v.unit if getattr(v, "unit", None) else (v.declaredType.unit if v.declaredType is not None
                                                        and getattr(v.declaredType, "unit", None) else None)
        variables[v.name] = Variable(name=v.name, value_reference=v.valueReference, type=type_name,
                                     causality=v.causality or "local", variability=v.variability or "continuous",
                                     unit=unit, start=v.start)
    dependencies: dict[str, list[str] | None] = {}
    for unknown in md.outputs:
        deps = unknown.dependencies
        dependencies[unknown.variable.name] = (None if deps is None else
                                               [d.name for d in deps if d.causality == "input"])
    for v in variables.values():
        if v.causality == "output" and v.name not in dependencies:
            dependencies[v.name] = None
    cs = md.coSimulation
    fixed_step = cs.fixedInternalStepSize if fmi3 else None
    if fixed_step is None and not cs.canHandleVariableCommunicationStepSize and md.defaultExperiment is not None:
        fixed_step = md.defaultExperiment.stepSize
    capabilities = Capabilities(fixed_step=float(fixed_step) if fixed_step else None,
                                can_get_and_set_state=bool(cs.canGetAndSetFMUstate),
                                can_serialize_state=bool(cs.canSerializeFMUstate),
                                can_handle_variable_step=bool(cs.canHandleVariableCommunicationStepSize),
                                fmi_version=md.fmiVersion, output_dependencies=dependencies)
    return FMUInterface(Header(md.fmiVersion, md.guid, cs.modelIdentifier), variables, capabilities,
                        {unit.name: unit for unit in md.unitDefinitions})


def kept_interface(folder: str | Path, kept: Path, label: str | Path) -> FMUInterface:
    """The interface of the extracted FMU ``folder``: from the file ``kept`` if it holds one, else read
    and kept there for the next process (a folder that cannot be written is no error)."""
    try:
        return _loaded(kept.read_text(encoding="utf-8"))
    except _NOT_OURS:
        pass  # none yet, or one that is not whole or not ours: read anew below
    interface = read_interface(folder, label)
    content = _plain(interface)
    text = _text(content)
    try:
        if _plain(_loaded(text)) != content:
            return interface  # something the file cannot hold exactly: read again next time
    except _NOT_OURS:
        return interface
    temporary = kept.with_name(f"{kept.name}.{os.getpid()}.tmp")
    try:
        temporary.write_text(text, encoding="utf-8")
        os.replace(temporary, kept)  # a reader sees the whole file or none
    except OSError:
        temporary.unlink(missing_ok=True)
    return interface


def _plain(interface: FMUInterface) -> dict:
    """The interface as JSON values only."""
    import attrs

    c = interface.capabilities
    return {"header": list(interface.header),
            "variables": [[v.name, v.value_reference, v.type, v.causality, v.variability, v.unit, v.start]
                          for v in interface.variables.values()],
            "capabilities": {"can_get_and_set_state": c.can_get_and_set_state,
                             "can_serialize_state": c.can_serialize_state,
                             "can_handle_variable_step": c.can_handle_variable_step,
                             "fmi_version": c.fmi_version, "fixed_step": c.fixed_step,
                             "output_dependencies": c.output_dependencies},
            "units": [attrs.asdict(unit) for unit in interface.units.values()]}


def _digest(content: dict) -> str:
    return hashlib.sha256(json.dumps(content, sort_keys=True).encode()).hexdigest()


def _text(content: dict) -> str:
    return json.dumps({"format": _FORMAT, "sha256": _digest(content), "interface": content})


def _loaded(text: str) -> FMUInterface:
    """The interface a kept file holds; one of _NOT_OURS for a file not whole or not ours."""
    from fmpy.model_description import BaseUnit, DisplayUnit, Unit

    data = json.loads(text)
    content = data["interface"]
    if data["format"] != _FORMAT or data["sha256"] != _digest(content):
        raise ValueError("not the content it was written with")
    variables = {row[0]: Variable(*row) for row in content["variables"]}
    units = {}
    for unit in content["units"]:
        base = unit["baseUnit"]
        units[unit["name"]] = Unit(name=unit["name"], baseUnit=None if base is None else BaseUnit(**base),
                                   displayUnits=[DisplayUnit(**display) for display in unit["displayUnits"]])
    return FMUInterface(Header(*content["header"]), variables, Capabilities(**content["capabilities"]), units)
