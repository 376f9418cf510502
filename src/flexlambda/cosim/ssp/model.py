"""What an SSP system structure says, as plain dataclasses.

The reader fills these from SystemStructure.ssd / .ssv files; the
co-simulation master builds its component graph from them. Nothing here
touches an FMU.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..units import Unit


@dataclass(frozen=True)
class Connector:
    """A connector of a component or of the system (ssd:Connector)."""

    name: str
    kind: str  # input, output, inout, parameter, calculatedParameter
    type: str | None = None  # Real, Integer, Boolean, String, Enumeration, Binary; None when not given
    unit: str | None = None


@dataclass(frozen=True)
class ParameterValue:
    """One parameter value of a parameter set (ssv:Parameter) or an inline binding."""

    name: str
    type: str  # Real, Integer, Boolean, String, Enumeration
    value: Any
    unit: str | None = None


@dataclass
class ParameterBinding:
    """A parameter set bound to a component or the system (ssd:ParameterBinding)."""

    source: Path | None  # the .ssv file, None for inline values
    prefix: str = ""
    values: dict[str, ParameterValue] = field(default_factory=dict)

    def named_values(self) -> dict[str, ParameterValue]:
        """The values under their names with the binding's prefix prepended."""
        return {self.prefix + name: value for name, value in self.values.items()}


@dataclass(frozen=True)
class LinearTransformation:
    """``end = factor * start + offset``, applied after unit conversion."""

    factor: float = 1.0
    offset: float = 0.0


@dataclass(frozen=True)
class Connection:
    """A connection from one connector to another (ssd:Connection)."""

    # An empty element name means a connector of the system itself.
    start_element: str
    start_connector: str
    end_element: str
    end_connector: str
    transformation: LinearTransformation | None = None
    # Units declared on the two connectors in the SSD (None where not declared;
    # the master then falls back to the FMU's own unit).
    start_unit: str | None = None
    end_unit: str | None = None
    suppress_unit_conversion: bool = False

    @property
    def start(self) -> str:
        return f"{self.start_element}.{self.start_connector}" if self.start_element else self.start_connector

    @property
    def end(self) -> str:
        return f"{self.end_element}.{self.end_connector}" if self.end_element else self.end_connector


@dataclass
class ComponentSpec:
    """A component of the system (ssd:Component): its FMU or URI, connectors and parameters."""

    name: str
    source: str  # resolved file path, or a URI such as remote://HOST:PORT kept verbatim
    type: str | None = None
    connectors: dict[str, Connector] = field(default_factory=dict)
    parameter_bindings: list[ParameterBinding] = field(default_factory=list)

    @property
    def is_remote(self) -> bool:
        return "://" in self.source and not self.source.startswith("file://")


@dataclass
class DefaultExperiment:
    """The SSD's default experiment: start and stop time, when given."""

    start_time: float | None = None
    stop_time: float | None = None


@dataclass
class SystemStructure:
    """A whole SSP system as read from its SSD (and archive): what the master builds on."""

    name: str
    components: dict[str, ComponentSpec]
    connections: list[Connection]
    parameter_bindings: list[ParameterBinding] = field(default_factory=list)
    units: dict[str, Unit] = field(default_factory=dict)
    default_experiment: DefaultExperiment = field(default_factory=DefaultExperiment)
    base_dir: Path = Path(".")
    system_connectors: dict[str, Connector] = field(default_factory=dict)
    ssd_path: Path | None = None
    # Keeps an extracted .ssp archive alive as long as this object (see reader).
    _tempdir: Any = field(default=None, repr=False, compare=False)

    def close(self) -> None:
        """Remove the directory an .ssp archive was extracted to (if any)."""
        if self._tempdir is not None:
            self._tempdir.cleanup()
            self._tempdir = None

    def __enter__(self) -> "SystemStructure":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def find_resource(self, name: str) -> Path | None:
        """A file shipped with the system (e.g. a scenario ``.ssv``), next to the SSD or under resources/."""
        for candidate in (self.base_dir / name, self.base_dir / "resources" / name):
            if candidate.is_file():
                return candidate
        return None
