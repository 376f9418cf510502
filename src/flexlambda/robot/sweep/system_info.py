"""What a sweep needs to know about the system before any run starts.

Read from the SSP alone (no FMU is loaded): the components and their
connectors (to refuse unknown parameter names), the nominal values (the
winners of the core's precedence order, cosim.ssp.parameters, which the
master applies), the scenarios it ships, and a digest of
every file a run depends on, which goes into each run's id: a rebuilt FMU or
an edited parameter file makes the old results stale.
"""
from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path

from ...cosim.errors import UserError
from ...cosim.master.compatibility import settable_kind
from ...cosim.ssp import read_system
from ...cosim.ssp.parameters import add_scenario, settings


@dataclass
class SystemInfo:
    path: Path
    digest: str
    connectors: dict[str, dict]  # component -> {name: Connector}
    nominal: dict[str, object] = field(default_factory=dict)  # COMPONENT.VARIABLE -> ParameterValue
    stop_time: float | None = None
    missing_fmus: list[str] = field(default_factory=list)

    def nominal_value(self, name: str) -> float | None:
        value = self.nominal.get(name)
        return float(value.value) if value is not None and value.type == "Real" else None

    def unit(self, name: str) -> str | None:
        """The unit of COMPONENT.VARIABLE: its connector's, else its parameter file's (check_parameter
        refuses a sweep where both are given and differ)."""
        component, _, variable = name.partition(".")
        connector = self.connectors.get(component, {}).get(variable)
        value = self.nominal.get(name)
        return (connector.unit if connector is not None else None) or (value.unit if value is not None else None)

    def check_parameter(self, name: str, option: str) -> None:
        """Refuse a name that no run could set, with the names that exist."""
        component, _, variable = name.partition(".")
        if component not in self.connectors:
            raise UserError(f"{option} {name}: no component {component!r} "
                            f"(components: {', '.join(self.connectors)})")
        connectors = self.connectors[component]
        connector = connectors.get(variable)
        value = self.nominal.get(name)
        if connector is None and value is None:
            known = [n for n, c in connectors.items() if c.kind == "parameter"]
            listed = ", ".join(known[:12]) + (", ..." if len(known) > 12 else "")
            raise UserError(f"{option} {name}: component {component!r} has no parameter {variable!r} "
                            f"(its parameters: {listed or 'none'})")
        if connector is not None and not settable_kind(connector.kind):
            raise UserError(f"{option} {name}: {variable!r} is an {connector.kind} of {component!r}, "
                            "not something a run can set")
        kind = (connector.type if connector is not None else None) or (value.type if value is not None else None)
        if kind not in (None, "Real"):
            raise UserError(f"{option} {name}: a sweep varies Real parameters; {name} is {kind}")
        if connector is not None and value is not None and connector.unit and value.unit \
                and connector.unit != value.unit:
            raise UserError(f"{option} {name}: the parameter file gives it in {value.unit!r}, the component "
                            f"in {connector.unit!r}; a sweep cannot tell which unit its values are in")


def _sha256(paths: list[Path]) -> str:
    digest = hashlib.sha256()
    for path in paths:
        digest.update(path.name.encode() + b"\0")
        with open(path, "rb") as handle:
            for block in iter(lambda: handle.read(1 << 20), b""):
                digest.update(block)
    return digest.hexdigest()


def inspect_system(path: str | Path, scenario: str | None) -> SystemInfo:
    """The SystemInfo of ``path`` (an .ssp archive, an .ssd or a folder) with ``scenario`` applied."""
    path = Path(path).resolve()
    with read_system(path) as spec:
        if scenario:
            add_scenario(spec, scenario)
        nominal = {name: setting.value for name, setting in settings(spec).items()}
        depends: list[Path] = [spec.ssd_path]
        missing = []
        for cspec in spec.components.values():
            depends += [binding.source for binding in cspec.parameter_bindings if binding.source is not None]
            if not cspec.is_remote:
                if Path(cspec.source).is_file():
                    depends.append(Path(cspec.source))
                else:
                    missing.append(f"{cspec.name}: {cspec.source}")
        depends += [binding.source for binding in spec.parameter_bindings if binding.source is not None]
        # An archive holds everything a run reads; a folder's runs read the files listed.
        digest = _sha256([path] if path.is_file() and path.suffix != ".ssd" else list(dict.fromkeys(depends)))
        return SystemInfo(path=path, digest=digest,
                          connectors={name: dict(c.connectors) for name, c in spec.components.items()},
                          nominal=nominal, stop_time=spec.default_experiment.stop_time, missing_fmus=missing)
