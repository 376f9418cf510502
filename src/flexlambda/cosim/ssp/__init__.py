"""Reading SSP 1.0 system structures and parameter sets (no FMU is touched here)."""
from .model import (ComponentSpec, Connection, Connector, DefaultExperiment, LinearTransformation,
                    ParameterBinding, ParameterValue, SystemStructure, Unit)
from .reader import read_parameter_set, read_parameter_units, read_system

__all__ = ["ComponentSpec", "Connection", "Connector", "DefaultExperiment", "LinearTransformation",
           "ParameterBinding", "ParameterValue", "SystemStructure", "Unit", "read_parameter_set", "read_parameter_units",
           "read_system"]
