"""Can an FMU take the place of an SSD component? Checked before anything is instantiated."""
from __future__ import annotations

from pathlib import Path

from ..ssp.model import ComponentSpec
from .component import ComponentError
from .fmu_component import read_interface

# SSD connector kind -> FMU causalities that fit it
_KINDS = {"input": {"input"}, "output": {"output"}, "parameter": {"parameter"},
          "calculatedParameter": {"calculatedParameter"}, "inout": {"input", "output"}}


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
        try:
            original = read_interface(spec.source)[1]
        except ComponentError:
            original = {}
    problems = []
    for connector in spec.connectors.values():
        variable = variables.get(connector.name)
        if variable is None:
            problems.append(f"no {connector.kind} {connector.name!r}")
            continue
        if variable.causality not in _KINDS[connector.kind]:
            problems.append(f"{connector.name!r} is a {variable.causality}, the SSD connector is {connector.kind}")
        before = original.get(connector.name)
        expected_type = connector.type or (before.type if before else None)
        if expected_type and variable.type != expected_type:
            problems.append(f"{connector.name!r} is {variable.type}, expected {expected_type}")
        expected_unit = connector.unit or (before.unit if before else None)
        if expected_unit and variable.unit and variable.unit != expected_unit:
            problems.append(f"{connector.name!r} has unit {variable.unit!r}, expected {expected_unit!r}")
    if needs_state and not capabilities.can_get_and_set_state:
        problems.append("cannot get/set its state, which iterative coupling needs")
    if step and capabilities.fixed_step:
        ratio = step / capabilities.fixed_step
        if abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio) or round(ratio) < 1:
            problems.append(f"accepts only whole multiples of {capabilities.fixed_step:g} s, not a step of {step:g} s")
    return problems
