"""Complete the modelDescription.xml that pythonfmu writes.

pythonfmu writes no units, no output dependencies, no InitialUnknowns, and
leaves the variability of non-Real variables at the default "continuous",
which FMI forbids. :func:`complete_model_description` adds what other tools
need, from what the slave class declares (see ``flexlambda.cosim.fmu.slave``).
"""
from __future__ import annotations

from dataclasses import dataclass, field

from lxml import etree

from ..errors import UserError
from ..units import BASE_UNITS, unit_exponents, unit_factor

# FMI 2.0 order of the children of <fmiModelDescription>
_ORDER = ("ModelExchange", "CoSimulation", "UnitDefinitions", "TypeDefinitions", "LogCategories",
          "DefaultExperiment", "VendorAnnotations", "ModelVariables", "ModelStructure")
_TYPES = ("Real", "Integer", "Boolean", "String", "Enumeration")


@dataclass
class Declarations:
    """What a slave class says about itself, as the builder reads it."""

    units: dict[str, str] = field(default_factory=dict)
    output_dependencies: dict[str, list[str]] = field(default_factory=dict)
    initial_dependencies: dict[str, list[str]] = field(default_factory=dict)
    can_handle_variable_step: bool = True
    can_get_and_set_state: bool = False
    can_serialize_state: bool = False

    @classmethod
    def of(cls, slave_class) -> "Declarations":
        return cls(units=dict(getattr(slave_class, "units", {}) or {}),
                   output_dependencies={k: list(v) for k, v in
                                        (getattr(slave_class, "output_dependencies", {}) or {}).items()},
                   initial_dependencies={k: list(v) for k, v in
                                         (getattr(slave_class, "initial_dependencies", {}) or {}).items()},
                   can_handle_variable_step=bool(getattr(slave_class, "can_handle_variable_step", True)),
                   can_get_and_set_state=bool(getattr(slave_class, "can_get_and_set_state", False)),
                   can_serialize_state=bool(getattr(slave_class, "can_serialize_state", False)))


def _insert_in_order(root, element) -> None:
    rank = _ORDER.index(element.tag)
    for index, child in enumerate(root):
        if child.tag in _ORDER and _ORDER.index(child.tag) > rank:
            root.insert(index, element)
            return
    root.append(element)


def unit_definitions(names: set[str]):
    """The <UnitDefinitions> element of ``names`` (cosim/units.py), alike in FMI 2.0 and 3.0."""
    definitions = etree.Element("UnitDefinitions")
    for name in sorted(names):
        unit = etree.SubElement(definitions, "Unit", name=name)
        base = etree.SubElement(unit, "BaseUnit")
        exponents = unit_exponents(name)
        for symbol in BASE_UNITS:
            if exponents.get(symbol):
                base.set(symbol, str(exponents[symbol]))
        if unit_factor(name) != 1.0:
            base.set("factor", repr(unit_factor(name)))
    return definitions


def _dependency_indices(what: str, output: str, names: list[str], index: dict[str, int],
                        allowed: dict[str, str]) -> str:
    indices = []
    for name in names:
        if name not in index:
            raise UserError(f"{what} of {output!r} names {name!r}, which is not a variable of the FMU")
        if allowed.get(name) is None:
            raise UserError(f"{what} of {output!r} names {name!r}, which cannot be a dependency "
                            f"(an input{' or parameter' if what == 'initial dependencies' else ''} is needed)")
        indices.append(index[name])
    return " ".join(str(i) for i in sorted(set(indices)))


def complete_model_description(xml: bytes, declared: Declarations) -> bytes:
    """The modelDescription ``xml`` with units, dependencies and capabilities filled in."""
    try:
        root = etree.fromstring(xml)
    except etree.XMLSyntaxError as exc:
        raise UserError(f"modelDescription.xml is not well-formed XML: {exc}") from None

    cosim = root.find("CoSimulation")
    if cosim is None:
        raise UserError("modelDescription.xml has no <CoSimulation> element")
    cosim.set("canHandleVariableCommunicationStepSize", str(declared.can_handle_variable_step).lower())
    cosim.set("canGetAndSetFMUstate", str(declared.can_get_and_set_state).lower())
    cosim.set("canSerializeFMUstate", str(declared.can_serialize_state and declared.can_get_and_set_state).lower())

    variables = root.find("ModelVariables")
    scalars = list(variables) if variables is not None else []
    index = {v.get("name"): i + 1 for i, v in enumerate(scalars)}
    causality = {v.get("name"): v.get("causality", "local") for v in scalars}
    unknown = sorted(set(declared.units) - set(index))
    if unknown:
        raise UserError(f"units are declared for {', '.join(unknown)}, which the FMU does not have")

    used_units: set[str] = set()
    missing: list[str] = []
    outputs: list[str] = []
    for variable in scalars:
        name = variable.get("name")
        type_element = next((child for child in variable if child.tag in _TYPES), None)
        if type_element is None:
            raise UserError(f"variable {name!r} has no type element")
        if type_element.tag == "Real":
            unit = declared.units.get(name)
            if unit is None:
                missing.append(name)
            else:
                unit_exponents(unit)  # unknown units fail here, with the list of known ones
                type_element.set("unit", unit)
                used_units.add(unit)
        elif variable.get("variability", "continuous") == "continuous":
            # Only Reals may be continuous; a String/Integer/Boolean changes at events.
            variable.set("variability", "discrete")
        if causality[name] == "output":
            outputs.append(name)
    if missing:
        raise UserError(f"no unit declared for the Real variable(s) {', '.join(missing)}")

    unknown = sorted(set(declared.output_dependencies) - set(outputs))
    if unknown:
        raise UserError(f"output dependencies are declared for {', '.join(unknown)}, which are not outputs")

    old = root.find("UnitDefinitions")
    if old is not None:
        root.remove(old)
    if used_units:
        _insert_in_order(root, unit_definitions(used_units))

    inputs = {name: name for name, c in causality.items() if c == "input"}
    knowns = {name: name for name, c in causality.items() if c in ("input", "parameter")}
    parameters = [name for name, c in causality.items() if c == "parameter"]

    structure = root.find("ModelStructure")
    if structure is not None:
        root.remove(structure)
    structure = etree.SubElement(root, "ModelStructure")
    if outputs:
        element = etree.SubElement(structure, "Outputs")
        for name in outputs:
            unknown_element = etree.SubElement(element, "Unknown", index=str(index[name]))
            if name in declared.output_dependencies:
                unknown_element.set("dependencies", _dependency_indices(
                    "output dependencies", name, declared.output_dependencies[name], index, inputs))
    # What the importer computes in initialization mode: calculated outputs and
    # calculated parameters, in the order of their indices.
    initial = [v.get("name") for v in scalars
               if (v.get("causality") == "output" and v.get("initial", "calculated") in ("calculated", "approx"))
               or v.get("causality") == "calculatedParameter"]
    if initial:
        element = etree.SubElement(structure, "InitialUnknowns")
        for name in initial:
            unknown_element = etree.SubElement(element, "Unknown", index=str(index[name]))
            if name in declared.initial_dependencies:
                names = declared.initial_dependencies[name]
            elif causality[name] == "calculatedParameter":
                names = parameters
            elif name in declared.output_dependencies:
                names = declared.output_dependencies[name] + parameters
            else:
                continue  # nothing declared: FMI reads that as "depends on all knowns"
            unknown_element.set("dependencies", _dependency_indices(
                "initial dependencies", name, names, index, knowns))
    etree.indent(root, space="  ")
    return etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True)
