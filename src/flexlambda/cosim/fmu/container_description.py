"""A system as fmu-manipulation-toolbox's FMU container description (its JSON format).

The toolbox's ``fmucontainer`` builds one FMU from several; given an .ssp it
wires the components but applies no parameter binding and exposes no output.
Its JSON description can do both: ``start`` values (here every value the
master would apply, ``ssp_single_binding.merged_parameters``) and ``output``
ports (here every output that is not connected, named ``COMPONENT.VARIABLE``). Its container steps
every FMU on the values of the previous exchange (our ``jacobi``).
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

from ..errors import UserError


def container_description(spec, merged: dict[str, dict[str, Any]], name: str, step: float) -> dict:
    """The JSON object for ``fmucontainer -container FILE.json -fmu-directory DIR``: FMUs by file name
    (in DIR), the container written to DIR/``name``."""
    from ..master.system import unit_table
    from ..units import conversion
    from .ssp_single_binding import _Interface

    fmus = {component: Path(c.source).name for component, c in spec.components.items()}
    interfaces = {component: _Interface(c.source) for component, c in spec.components.items()}
    units = unit_table(spec, interfaces)
    links = []
    for connection in spec.connections:
        where = f"{spec.ssd_path}: connection {connection.start} -> {connection.end}"
        if not connection.start_element or not connection.end_element:
            raise UserError(f"{where}: the FMU container has no system connectors")
        start_var = interfaces[connection.start_element].variables[connection.start_connector]
        end_var = interfaces[connection.end_element].variables[connection.end_connector]
        same = connection.suppress_unit_conversion or conversion(
            connection.start_unit or start_var.unit, connection.end_unit or end_var.unit, units, where) == (1.0, 0.0)
        if connection.transformation is not None or not same:
            raise UserError(f"{where}: the FMU container cannot convert units or transform values")
        links.append([fmus[connection.start_element], connection.start_connector,
                      fmus[connection.end_element], connection.end_connector])
    connected = {(link[0], link[1]) for link in links}  # the container keeps a linked output to itself
    outputs, starts = [], []
    for component, fmu in fmus.items():
        variables = interfaces[component].variables
        outputs += [[fmu, v.name, f"{component}.{v.name}"]
                    for v in sorted(variables.values(), key=lambda v: v.value_reference)
                    if v.causality == "output" and (fmu, v.name) not in connected]
        starts += [[fmu, variable, value] for variable, value in merged.get(component, {}).items()]
    return {"name": name, "step_size": step, "mt": False, "sequential": False,
            "auto_link": False, "auto_input": False, "auto_output": False, "auto_parameter": False,
            "auto_local": False, "fmu": list(fmus.values()), "link": links, "output": outputs, "start": starts}


def write_container_description(source: str | Path, out_path: str | Path, *, scenario: str | None = None,
                                params=(), name: str, step: float) -> Path:
    """Write ``out_path`` (.json): the system ``source`` with ``scenario`` and ``params`` as start values."""
    import json

    from ..ssp.parameters import add_scenario
    from ..ssp import read_system
    from .ssp_single_binding import merged_parameters

    out_path = Path(out_path)
    with read_system(source) as spec:
        if scenario:
            add_scenario(spec, scenario)
        description = container_description(spec, merged_parameters(spec, list(params)), name, step)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    out_path.write_text(json.dumps(description, indent=1) + "\n", encoding="utf-8")
    return out_path
