"""An .ssp for tools that apply one parameter binding per component, or none.

SSP lets a component take several ParameterBindings and the system take more
(a scenario), applied in order; our master does that. Other tools do not:
libcosim applies only the first binding of each component and none at system
level, Ecos none unless a parameter set is named, fmu-manipulation-toolbox's
container none. :func:`pack_single_binding_ssp` writes a variant of a system
in which that does not matter: every component has exactly one binding, a
parameter set holding every value the master would apply to it (its own
bindings, then the system-level sets, then the scenario, then ``params``:
the master's layering, ``master.system.parameter_values``), in the FMU's
own units, and no system-level binding is left. A tool that applies the first
binding runs that experiment; one that applies none runs the FMUs' start values.
"""
from __future__ import annotations

import zipfile
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from lxml import etree

from ..errors import UserError
from .ssp_pack import SSD_NS

SSV_NS = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
_SSV_TYPES = {"Real": "Real", "Integer": "Integer", "Enumeration": "Integer", "Boolean": "Boolean",
              "String": "String"}


class _Interface:
    """A component as far as the parameter layering needs it: its variables and unit definitions."""

    def __init__(self, source: str):
        from ..master.fmu_component import read_interface

        _, self.variables, _, self.unit_definitions = read_interface(source)


def merged_parameters(spec, params: Iterable[str] = ()) -> dict[str, dict[str, Any]]:
    """component -> {variable: value in the FMU's unit}: what the master applies to ``spec``."""
    # A thin caller of the master's own layering: the same precedence, conversions and errors.
    from ..master.system import parameter_values

    return parameter_values(spec, {name: _Interface(c.source) for name, c in spec.components.items()}, params)


def _ssv(name: str, values: dict[str, Any], variables) -> bytes:
    root = etree.Element(f"{{{SSV_NS}}}ParameterSet", nsmap={"ssv": SSV_NS}, version="1.0", name=name)
    holder = etree.SubElement(root, f"{{{SSV_NS}}}Parameters")
    for variable_name in sorted(values, key=lambda n: variables[n].value_reference):
        value = values[variable_name]
        kind = _SSV_TYPES[variables[variable_name].type]
        parameter = etree.SubElement(holder, f"{{{SSV_NS}}}Parameter", name=variable_name)
        text = ("true" if value else "false") if kind == "Boolean" else \
            repr(float(value)) if kind == "Real" else str(value)
        etree.SubElement(parameter, f"{{{SSV_NS}}}{kind}", value=text)
    return etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True)


def _rebind(ssd_path: Path, files: dict[str, str], note: str) -> bytes:
    """The SSD with every ParameterBindings element replaced by one binding per component."""
    tree = etree.parse(str(ssd_path))
    for bindings in list(tree.iter(f"{{{SSD_NS}}}ParameterBindings")):
        bindings.getparent().remove(bindings)
    for component in tree.iter(f"{{{SSD_NS}}}Component"):
        name = component.get("name")
        after = [child for child in component if etree.QName(child).localname in ("Connectors", "ElementGeometry")]
        holder = etree.Element(f"{{{SSD_NS}}}ParameterBindings")
        etree.SubElement(holder, f"{{{SSD_NS}}}ParameterBinding", source=files[name])
        if after:
            after[-1].addnext(holder)
        else:
            component.insert(0, holder)
        component.set("source", f"resources/{Path(component.get('source')).name}")
    tree.getroot().insert(0, etree.Comment(f" {note} "))
    return etree.tostring(tree, xml_declaration=True, encoding="UTF-8", pretty_print=True)


def pack_single_binding_ssp(source: str | Path, out_path: str | Path, *, scenario: str | None = None,
                            params: Iterable[str] = (), set_name: str | None = None) -> Path:
    """Write ``out_path`` (.ssp): the system ``source`` (SSD folder, .ssd or .ssp) with ``scenario``
    and ``params`` (COMPONENT.VARIABLE=VALUE) merged into one binding per component.

    Every component's parameter set is named ``set_name`` (default: the archive's stem), the name
    a tool that applies a set only when named at initialization (Ecos) is given.
    """
    from ..ssp.parameters import add_scenario
    from ..ssp import read_system

    params = list(params)
    out_path = Path(out_path)
    set_name = set_name or out_path.stem
    with read_system(source) as spec:
        if spec.ssd_path is None:
            raise UserError(f"{source}: no SSD file to rewrite")
        if scenario:
            add_scenario(spec, scenario)
        merged = merged_parameters(spec, params)
        fmus = {name: Path(c.source) for name, c in spec.components.items()}
        if len({p.name for p in fmus.values()}) != len(set(fmus.values())):
            raise UserError("two different FMUs with the same file name cannot share resources/")
        ssv_files = {name: f"resources/{name}.parameters.ssv" for name in spec.components}
        note = (f"{spec.name}: every component's values in its one binding, parameter set {set_name!r} "
                f"(scenario {scenario or 'none'}{'; ' + ', '.join(params) if params else ''}), "
                f"written by flexlambda for tools that apply one binding per component")
        ssd = _rebind(spec.ssd_path, ssv_files, note.replace("--", "- -"))
        out_path.parent.mkdir(parents=True, exist_ok=True)
        partial = out_path.with_suffix(out_path.suffix + ".partial")
        with zipfile.ZipFile(partial, "w", compression=zipfile.ZIP_DEFLATED) as archive:
            archive.writestr("SystemStructure.ssd", ssd)
            for name, entry in ssv_files.items():
                variables = _Interface(str(fmus[name])).variables
                archive.writestr(entry, _ssv(set_name, merged[name], variables))
            for path in sorted(set(fmus.values())):  # FMUs are zip archives already: stored, not recompressed
                archive.write(path, f"resources/{path.name}", compress_type=zipfile.ZIP_STORED)
        partial.replace(out_path)
    return out_path
