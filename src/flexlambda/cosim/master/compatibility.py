"""Does an FMU fit an SSD component's connectors, and can it take the place of the component?
Checked before anything is instantiated."""
from __future__ import annotations

from pathlib import Path

from ..ssp.model import ComponentSpec, Connector
from ..value_types import fmi2_type
from .component import ComponentError

# The one rule for an FMU variable behind an SSD connector, used by the system build,
# --replace and `validate`. SSP 1.0 (Connector/@kind): for FMI 2.0 "the causality of the
# variable must match the kind of the connector", so a parameter connector names a
# parameter, never an input. ``inout`` is defined for signal dictionary references,
# whose direction follows from their connections: here it names an input or an output.
FITTING_CAUSALITIES = {"input": {"input"}, "output": {"output"}, "parameter": {"parameter"},
                       "calculatedParameter": {"calculatedParameter"}, "inout": {"input", "output"}}
# A connection's ends (SSP 1.0, Connection): values flow from an output to an input (the
# standard's other kind, calculatedParameter to parameter, is not run by this master).
CONNECTION_ENDS = {"start": "output", "end": "input"}


# What a parameter set (or --param) may set before initialization: not a constant and not
# what the FMU computes (outputs, calculated parameters) or the independent variable.
UNSETTABLE_CAUSALITIES = ("output", "calculatedParameter", "independent")


def unsettable(variable) -> str | None:
    """Why a parameter set cannot set ``variable``, or None when it can."""
    if variable.causality in UNSETTABLE_CAUSALITIES or variable.variability == "constant":
        return f"it is a {variable.causality} ({variable.variability}) and cannot be set"
    return None


def settable_kind(kind: str) -> bool:
    """Can a parameter set set a variable behind a connector of this kind?"""
    return any(causality not in UNSETTABLE_CAUSALITIES for causality in FITTING_CAUSALITIES[kind])


def connector_mismatches(connector: Connector, variable, before=None) -> list[str]:
    """What keeps ``variable`` (an FMU's, with causality, type and unit; None when the FMU
    has none of that name) from standing behind ``connector`` (empty: it fits).

    Type and unit are compared with what the SSD declares, else with ``before``,
    the variable of the FMU the SSD named (for a replacement).
    """
    if variable is None:
        return [f"no {connector.kind} {connector.name!r}"]
    problems = []
    if variable.causality not in FITTING_CAUSALITIES[connector.kind]:
        problems.append(f"{connector.name!r} is a {variable.causality}, the SSD connector is {connector.kind}")
    expected_type = connector.type or (before.type if before else None)
    if expected_type and fmi2_type(variable.type) != expected_type:
        problems.append(f"{connector.name!r} is {fmi2_type(variable.type)}, expected {expected_type}")
    expected_unit = connector.unit or (before.unit if before else None)
    if expected_unit and variable.unit and variable.unit != expected_unit:
        problems.append(f"{connector.name!r} has unit {variable.unit!r}, expected {expected_unit!r}")
    return problems


# A connector of the system itself: an input (or a parameter) is a constant source for the
# components, an output takes a component's output.
SYSTEM_CONNECTION_KINDS = {"start": ("input", "inout", "parameter"), "end": ("output", "inout")}


def system_end_mismatch(connector: Connector, side: str) -> str | None:
    """Why the system's ``connector`` cannot be the ``side`` of a connection, or None when it can."""
    if connector.kind in SYSTEM_CONNECTION_KINDS[side]:
        return None
    return f"the system connector {connector.name!r} is a {connector.kind}, which cannot be the {side} of a connection"


def connection_end_mismatch(name: str, variable, side: str) -> str | None:
    """Why ``variable`` (COMPONENT.VARIABLE ``name``) cannot be the ``side`` ("start"/"end") of a
    connection, or None when it can."""
    wanted = CONNECTION_ENDS[side]
    if variable.causality == wanted:
        return None
    return f"{name} is a {variable.causality}, but the {side} of a connection must be an {wanted}"


def _interface(name: str, source: str):
    """Variables and capabilities of an FMU file, or of a component served at remote://HOST:PORT."""
    from ..remote.protocol import is_remote_source

    if is_remote_source(source):
        from ..remote.client import RemoteComponent

        remote = RemoteComponent(name, source)
        try:
            return remote.variables, remote.capabilities
        finally:
            remote.close()
    from .fmu_component import read_interface

    _, variables, capabilities, _ = read_interface(source)
    return variables, capabilities


def replacement_mismatches(spec: ComponentSpec, replacement: str | Path, *, step: float | None = None,
                           needs_state: bool = False) -> list[str]:
    """Everything about ``replacement`` that does not fit ``spec``'s connectors (empty: it fits).

    Type and unit are compared with what the SSD declares, or else with the
    FMU the SSD names (when that file exists).
    """
    try:
        variables, capabilities = _interface(spec.name, str(replacement))
    except ComponentError as exc:
        return [str(exc)]
    original = {}
    if not spec.is_remote and Path(spec.source).is_file():
        from .fmu_component import read_interface

        try:
            original = read_interface(spec.source)[1]
        except ComponentError:
            original = {}
    problems = [problem for connector in spec.connectors.values()
                for problem in connector_mismatches(connector, variables.get(connector.name),
                                                    original.get(connector.name))]
    if needs_state and not capabilities.can_get_and_set_state:
        problems.append("cannot get/set its state, which iterative coupling needs")
    if step and capabilities.fixed_step:
        ratio = step / capabilities.fixed_step
        if abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio) or round(ratio) < 1:
            problems.append(f"accepts only whole multiples of {capabilities.fixed_step:g} s, not a step of {step:g} s")
    return problems
