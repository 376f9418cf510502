"""The component graph of one co-simulation, built from an SSP system structure.

``build_system`` loads every component, checks its connectors and the
connections against the FMUs (the rules of compatibility.py), folds unit
conversion and LinearTransformation into one factor/offset per connection, and
gives each FMU the values of the SSP precedence order (cosim.ssp.parameters:
FMU start values < component bindings < system bindings (scenario last) <
``--param`` overrides), typed and converted into the FMU variables' units.
``System.initialize`` then runs FMI initialization and settles the connected
inputs by fixed-point iteration. ``System.free`` ends every instance in a fixed
order (terminate -> freeInstance -> unload), whatever happened before.

Values move through one vector ``y`` of every connected (or recorded) output:
each component reads its outputs in one batch into a slice of ``y`` and gets its
inputs in one batch as ``factor * y[index] + offset``.
"""
from __future__ import annotations

import copy

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ..errors import UserError
from ..ssp.model import ComponentSpec, ParameterValue, SystemStructure, Unit
from ..ssp.parameters import PARAM_ORIGIN, Setting, settings
from ..value_types import typed
from ..units import conversion, convert, units_of
from .compatibility import connection_end_mismatch, connector_mismatches, system_end_mismatch, unsettable
from .component import Component, ComponentError, Variable


# The fixed-point iteration that settles the connected inputs at initialization.
INIT_MAX_ITERATIONS, INIT_TOLERANCE = 100, 1e-10


class CosimulationError(UserError):
    """A run that failed after it started; ``partial`` holds what was recorded up to the failure."""

    def __init__(self, message: str, partial: Any = None):
        super().__init__(message)
        self.partial = partial

    def amended(self, message: str | None = None, partial: Any = None) -> "CosimulationError":
        """The same failure (type and attributes) with another message and/or the partial result."""
        other = copy.copy(self)
        if message is not None:
            other.args = (message,)
        if partial is not None:
            other.partial = partial
        return other


class Interrupted(CosimulationError):
    """A run stopped between two steps by Ctrl-C, SIGTERM or SIGHUP: not a result.

    Its exit status is the shell's for the signal: 128 + its number (130 for Ctrl-C).
    """

    def __init__(self, message: str, partial=None, signum: int = 2):
        super().__init__(message, partial)
        self.signum = signum
        self.exit_status = 128 + signum


# -- components ------------------------------------------------------------------

# URI scheme -> factory(spec) -> Component; e.g. the remote engineer registers "remote".
SCHEMES: dict[str, Callable[[ComponentSpec], Component]] = {}


def register_scheme(scheme: str, factory: Callable[[ComponentSpec], Component]) -> None:
    SCHEMES[scheme] = factory


def make_component(spec: ComponentSpec) -> Component:
    """A Component for an SSD component: a local FMU file, or a URI handled by a registered scheme."""
    if spec.is_remote:
        scheme = spec.source.split("://", 1)[0]
        if scheme not in SCHEMES and scheme == "remote":
            try:  # the remote transport registers itself on import, when it is installed
                from ..remote import client  # noqa: F401
            except ImportError:
                pass
        if scheme not in SCHEMES:
            raise UserError(f"component {spec.name!r}: no transport for {spec.source!r} "
                            f"(known schemes: {', '.join(sorted(SCHEMES)) or 'none'})")
        return SCHEMES[scheme](spec)
    if not Path(spec.source).is_file():
        raise UserError(f"component {spec.name!r}: FMU not found: {spec.source}")
    from .fmu_component import LocalFMU
    try:
        return LocalFMU(spec.name, spec.source)
    except ComponentError as exc:
        raise UserError(str(exc)) from None


# -- values ------------------------------------------------------------------------

def coerce(variable: Variable, value: Any, where: str) -> Any:
    """A parameter value (from an .ssv or the command line) as the FMU variable's type."""
    try:
        return typed(variable.type, value)
    except ValueError:
        raise UserError(f"{where}: {value!r} is not a valid {variable.type} for {variable.name!r}") from None


@dataclass
class Coupling:
    """The resolved inputs of one component: ``u = factor * y[index] + offset``."""

    component: str
    input_vrs: list[int]
    input_names: list[str]
    index: np.ndarray
    factor: np.ndarray
    offset: np.ndarray
    sources: list[str]  # COMPONENT.VARIABLE feeding each input


@dataclass
class System:
    """The built system: its components, parameters, and the couplings between them."""

    spec: SystemStructure
    components: dict[str, Component]
    parameters: dict[str, dict[str, Any]]
    outputs: dict[str, list[str]]  # component -> names of the outputs read into y, in y order
    output_slices: dict[str, slice]
    couplings: dict[str, Coupling]
    y: np.ndarray
    output_names: list[str]  # COMPONENT.VARIABLE of every y entry
    ignored_parameters: list[str] = field(default_factory=list)
    connected_outputs: list[str] = field(default_factory=list)
    readers: dict[str, Callable[[], np.ndarray]] = field(default_factory=dict)
    writers: dict[str, Callable[[np.ndarray], None]] = field(default_factory=dict)
    _instantiated: list[str] = field(default_factory=list)
    _initialized: set = field(default_factory=set)

    # -- value movement (the step loop uses the same pieces) -------------------------
    def read_outputs(self, name: str) -> None:
        if name in self.readers:
            self.y[self.output_slices[name]] = self.readers[name]()

    def write_inputs(self, name: str) -> None:
        if name in self.writers:
            c = self.couplings[name]
            self.writers[name](c.factor * self.y[c.index] + c.offset)

    # -- life cycle -------------------------------------------------------------------
    def instantiate(self) -> None:
        for name, component in self.components.items():
            component.instantiate()
            self._instantiated.append(name)
            self._apply_parameters(name)

    def _apply_parameters(self, name: str) -> None:
        component = self.components[name]
        by_type: dict[str, tuple[list[int], list[Any]]] = {}
        for var_name, value in self.parameters.get(name, {}).items():
            variable = component.variables[var_name]
            vrs, values = by_type.setdefault(variable.type, ([], []))
            vrs.append(variable.value_reference)
            values.append(value)
        setters = {"Real": component.set_real, "Integer": component.set_integer,
                   "Enumeration": component.set_integer, "Boolean": component.set_boolean,
                   "String": component.set_string}
        for kind, (vrs, values) in by_type.items():
            setters[kind](vrs, values)

    def prepare_batches(self) -> None:
        """Build the per-component batched readers/writers (after instantiation)."""
        for name, component in self.components.items():
            outputs = self.outputs[name]
            if outputs:
                self.readers[name] = component.real_reader(
                    [component.variables[o].value_reference for o in outputs])
            coupling = self.couplings.get(name)
            if coupling is not None and coupling.input_vrs:
                self.writers[name] = component.real_writer(coupling.input_vrs)

    def initialize(self, start_time: float, stop_time: float | None, order: list[str]) -> int:
        """FMI 2.0 initialization; returns the fixed-point iterations the inputs needed to settle."""
        if not self._instantiated:
            self.instantiate()
        self.prepare_batches()
        for component in self.components.values():
            component.setup_experiment(start_time, stop_time, None)  # no tolerance: the FMUs' own
        for name, component in self.components.items():
            component.enter_initialization_mode()
            self._initialized.add(name)
        iterations = self.settle(order, INIT_MAX_ITERATIONS, INIT_TOLERANCE, "initialization")
        for component in self.components.values():
            component.exit_initialization_mode()
        for name in order:  # the outputs at the start time, as the FMUs computed them after init
            self.read_outputs(name)
        return iterations

    def settle(self, order: list[str], max_iterations: int, tolerance: float, what: str) -> int:
        """Propagate outputs to inputs in ``order`` until ``y`` stops changing (algebraic loops)."""
        for name in order:
            self.read_outputs(name)
        for iteration in range(1, max_iterations + 1):
            before = self.y.copy()
            for name in order:
                self.write_inputs(name)
                self.read_outputs(name)
            change = np.abs(self.y - before)
            if not change.size or np.all(change <= tolerance * (1.0 + np.abs(self.y))):
                return iteration
        worst = int(np.argmax(change))
        raise CosimulationError(f"{what}: the algebraic loop did not settle in {max_iterations} iterations "
                                f"(largest change {change[worst]:.3g} at {self.output_names[worst]})")

    def free(self) -> None:
        """terminate -> freeInstance (-> unload) for every instance, in reverse order; never raises."""
        errors = []
        for name in reversed(self._instantiated):
            component = self.components[name]
            try:
                if name in self._initialized:
                    component.terminate()
            except Exception as exc:  # a failed FMU may refuse to terminate; it must still be freed
                errors.append(str(exc))
            try:
                component.free()
            except Exception as exc:
                errors.append(str(exc))
        self._instantiated.clear()
        self._initialized.clear()
        self.readers.clear()
        self.writers.clear()
        self.free_errors = errors


# -- building ----------------------------------------------------------------------

def parameter_values(spec: SystemStructure, components: dict, params: list[str] = ()) -> dict[str, dict[str, Any]]:
    """component -> {variable: value in the FMU's unit}: what the master applies to each of ``components``
    (anything with ``variables`` and ``unit_definitions``), by the one layering rule (ssp.parameters)."""
    return _collect_parameters(settings(spec, list(params)), components, unit_table(spec, components))[0]


def unit_table(spec: SystemStructure, components: dict[str, Component]) -> dict[str, Unit]:
    """Every unit the system's connections and values may name: the SSD's, then the FMUs' (units_of)."""
    return units_of(spec.units, [unit for component in components.values()
                                 for unit in getattr(component, "unit_definitions", {}).values()])


def _check_connectors(spec: SystemStructure, components: dict[str, Component]) -> None:
    for cspec in spec.components.values():
        variables = components[cspec.name].variables
        problems = [problem for connector in cspec.connectors.values()
                    for problem in connector_mismatches(connector, variables.get(connector.name))]
        if problems:
            raise UserError(f"{spec.ssd_path}: component {cspec.name!r} ({cspec.source}): " + "; ".join(problems))


def _collect_parameters(settings: dict[str, Setting], components: dict[str, Component],
                        units: dict[str, Unit]) -> tuple[dict[str, dict[str, Any]], list[str]]:
    """The values each FMU gets (typed, in its variables' units) and the names no FMU takes."""
    parameters: dict[str, dict[str, Any]] = {name: {} for name in components}
    ignored = []
    for setting in settings.values():
        component, variable_name, value, where = setting.component, setting.variable, setting.value, setting.origin
        if not component:
            continue  # a connector of the system: a constant source (see _resolve)
        if component not in components or variable_name not in components[component].variables:
            if setting.origin != PARAM_ORIGIN:
                ignored.append(setting.name)  # SSP: names without a matching variable are ignored
            elif component not in components:
                raise UserError(f"--param {setting.name}: no component {component!r} "
                                f"(components: {', '.join(components)})")
            else:
                raise UserError(f"--param {setting.name}: component {component!r} has no variable "
                                f"{variable_name!r}")
            continue
        variable = components[component].variables[variable_name]
        problem = unsettable(variable)
        if problem:
            raise UserError(f"{where}: {component}.{variable_name}: {problem}")
        if isinstance(value, ParameterValue):
            number = value.value
            if value.type == "Real" and variable.type == "Real":
                number = convert(number, value.unit, variable.unit, units, f"{where}: {component}.{variable_name}")
            parameters[component][variable_name] = coerce(variable, number, where)
        else:
            parameters[component][variable_name] = coerce(variable, value, where)
    return parameters, ignored


def build_system(spec: SystemStructure, params: list[str] = (), record: list[str] | None = None,
                 factory: Callable[[ComponentSpec], Component] = make_component) -> System:
    """Load the components of ``spec`` and resolve its connections (nothing is instantiated yet)."""
    components: dict[str, Component] = {}
    try:
        for cspec in spec.components.values():
            components[cspec.name] = factory(cspec)
        return _resolve(spec, components, list(params), record)
    except BaseException:
        for component in components.values():
            try:
                component.free()
            except Exception:
                pass
        raise


def _resolve(spec: SystemStructure, components: dict[str, Component], params: list[str],
             record: list[str] | None) -> System:
    _check_connectors(spec, components)
    units = unit_table(spec, components)
    values = settings(spec, params)
    parameters, ignored = _collect_parameters(values, components, units)

    # System input connectors act as constant sources (their value from a system-level binding).
    system_inputs = {name: 0.0 for name, c in spec.system_connectors.items() if not system_end_mismatch(c, "start")}
    for name, setting in values.items():
        if not setting.component and name in system_inputs:
            system_inputs[name] = float(setting.value.value)

    links = []  # (source element, source variable, end component, end variable, factor, offset)
    for connection in spec.connections:
        where = f"{spec.ssd_path}: connection {connection.start} -> {connection.end}"
        for side, element, connector in (("start", connection.start_element, connection.start_connector),
                                         ("end", connection.end_element, connection.end_connector)):
            problem = None if element else system_end_mismatch(spec.system_connectors[connector], side)
            if problem:
                raise UserError(f"{where}: {problem}")
        if not connection.end_element:
            continue  # to a system output: recorded under the source's name
        end_var = components[connection.end_element].variables[connection.end_connector]
        problem = connection_end_mismatch(connection.end, end_var, "end")
        if connection.start_element:
            start_var = components[connection.start_element].variables[connection.start_connector]
            problem = connection_end_mismatch(connection.start, start_var, "start") or problem
        if problem:
            raise UserError(f"{where}: {problem}")
        if connection.start_element:
            start_unit = connection.start_unit or start_var.unit
        else:
            start_var, start_unit = None, connection.start_unit
        for var in (start_var, end_var):
            if var is not None and var.type != "Real":
                raise UserError(f"{where}: only Real connections are supported "
                                f"({var.name} is {var.type})")
        factor, offset = (1.0, 0.0) if connection.suppress_unit_conversion else \
            conversion(start_unit, connection.end_unit or end_var.unit, units, where)
        if connection.transformation is not None:
            t = connection.transformation
            factor, offset = t.factor * factor, t.factor * offset + t.offset
        links.append((connection.start_element, connection.start_connector,
                      connection.end_element, connection.end_connector, factor, offset))

    seen_inputs = {}
    for start_el, start_con, end_el, end_con, _, _ in links:
        key = (end_el, end_con)
        if key in seen_inputs:
            raise UserError(f"{spec.ssd_path}: input {end_el}.{end_con} is connected twice "
                            f"({seen_inputs[key]} and {start_el or '(system)'}.{start_con})")
        seen_inputs[key] = f"{start_el or '(system)'}.{start_con}"

    # Outputs read into y: every connected output, then extra recorded ones, per component.
    outputs: dict[str, list[str]] = {name: [] for name in components}
    connected = []
    for start_el, start_con, *_ in links:
        if start_el and start_con not in outputs[start_el]:
            outputs[start_el].append(start_con)
            connected.append(f"{start_el}.{start_con}")
    for connection in spec.connections:  # outputs wired to system outputs count as connected
        if not connection.end_element and connection.start_element:
            if connection.start_connector not in outputs[connection.start_element]:
                outputs[connection.start_element].append(connection.start_connector)
                connected.append(connection.start)
    for name in record or []:
        component, _, variable = name.partition(".")
        if component not in components or variable not in components[component].variables:
            raise UserError(f"cannot record {name!r}: no such COMPONENT.VARIABLE")
        if components[component].variables[variable].type != "Real":
            raise UserError(f"cannot record {name!r}: only Real variables are recorded")
        if variable not in outputs[component]:
            outputs[component].append(variable)

    # Each batch in value-reference order: FMUs tend to number their variables in the order
    # they store them, so a batch in that order is often one contiguous block for the FMU
    # (ours then hand out or take the whole list; see flexlambda/cosim/fmu/slave.py).
    for name, names in outputs.items():
        names.sort(key=lambda n, variables=components[name].variables: variables[n].value_reference)
    output_slices, output_names, position = {}, [], 0
    for name, names in outputs.items():
        output_slices[name] = slice(position, position + len(names))
        output_names += [f"{name}.{n}" for n in names]
        position += len(names)
    constants = list(system_inputs)
    y = np.zeros(position + len(constants))
    y[position:] = [system_inputs[c] for c in constants]
    output_names += constants

    def index_of(element: str, connector: str) -> int:
        if not element:
            return position + constants.index(connector)
        return output_slices[element].start + outputs[element].index(connector)

    couplings = {}
    for name, component in components.items():
        mine = sorted((link for link in links if link[2] == name),
                      key=lambda link: component.variables[link[3]].value_reference)
        couplings[name] = Coupling(
            component=name,
            input_vrs=[component.variables[l[3]].value_reference for l in mine],
            input_names=[l[3] for l in mine],
            index=np.array([index_of(l[0], l[1]) for l in mine], dtype=np.intp),
            factor=np.array([l[4] for l in mine]), offset=np.array([l[5] for l in mine]),
            sources=[f"{l[0]}.{l[1]}" if l[0] else l[1] for l in mine])
    return System(spec=spec, components=components, parameters=parameters, outputs=outputs,
                  output_slices=output_slices, couplings=couplings, y=y, output_names=output_names,
                  ignored_parameters=ignored, connected_outputs=connected)
