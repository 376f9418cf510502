"""Bringing a system to a safe state when a run has to stop on a fault.

What "safe" means is the system's business, not the master's: a list of
``input=value`` pairs (for the robot ``u1=0, u2=0``: drive forces zero). A
pair ``NAME=VALUE`` applies to every component that has an input ``NAME``;
``COMPONENT.NAME=VALUE`` to that component only. The pairs come from the
caller (``flexlambda run --safe u1=0 ...``) or from the SSD, as a system
annotation::

    <ssc:Annotation type="org.flexlambda.safe-state">
      <SafeState>
        <Input name="u1" value="0"/>
        <Input name="plant.u2" value="0"/>
      </SafeState>
    </ssc:Annotation>

``safe_stop`` sends the pairs to every component it can still reach (a
remote component whose link failed is skipped: it protects itself, as the
hardware stand-in does with its watchdog), each with a short timeout, so the
stop takes a bounded time however many components have failed.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Mapping

from .component import Component, ComponentError

ANNOTATION_TYPE = "org.flexlambda.safe-state"
SAFE_CALL_TIMEOUT = 1.0


@dataclass(frozen=True)
class SafeState:
    """The inputs commanded after a failure, by [COMPONENT.]INPUT."""

    values: dict[str, float | int | bool | str] = field(default_factory=dict)

    @classmethod
    def parse(cls, pairs: Iterable[str]) -> "SafeState":
        """From ``NAME=VALUE`` strings; the value is a number, true or false."""
        values = {}
        for pair in pairs:
            name, sep, text = pair.partition("=")
            if not sep or not name.strip():
                raise ValueError(f"a safe-state entry must read NAME=VALUE, got '{pair}'")
            values[name.strip()] = _value(text.strip())
        return cls(values)

    def merged(self, other: "SafeState") -> "SafeState":
        return SafeState({**self.values, **other.values})

    def for_component(self, component: Component) -> dict[str, float | int | bool | str]:
        """The pairs that concern ``component``'s inputs (a qualified name wins over a plain one)."""
        plain, qualified = {}, {}
        for key, value in self.values.items():
            owner, dot, rest = key.partition(".")
            if dot and owner == component.name and rest in component.variables:
                qualified[rest] = value
            elif key in component.variables:  # a plain name, which may itself contain dots
                plain[key] = value
        chosen = {**plain, **qualified}
        return {name: value for name, value in chosen.items()
                if component.variables[name].causality == "input"}

    def __bool__(self) -> bool:
        return bool(self.values)


def _value(text: str) -> float | bool:
    if text.lower() in ("true", "false"):
        return text.lower() == "true"
    try:
        return float(text)
    except ValueError:
        raise ValueError(f"a safe-state value must be a number, true or false, got '{text}'") from None


def read_safe_state(ssd_path: str | Path) -> SafeState:
    """The safe-state annotation of an SSD file (empty when it has none); the file parsed as the SSP
    reader parses it (UserError for one that is not XML)."""
    from ..ssp.reader import parse_xml

    root = parse_xml(Path(ssd_path), "system structure")
    values = {}
    for annotation in root.iterfind(".//{*}Annotation"):
        if annotation.get("type") != ANNOTATION_TYPE:
            continue
        for entry in annotation.iterfind(".//{*}Input"):
            name, value = entry.get("name"), entry.get("value")
            if not name or value is None:
                raise ValueError(f"{ssd_path}: a safe-state Input needs a name and a value")
            values[name] = _value(value)
    return SafeState(values)


@dataclass
class SafeStopReport:
    """What a safe stop achieved: the values each component accepted, and what did not arrive."""

    commanded: dict[str, dict] = field(default_factory=dict)  # component -> the values it accepted
    unreachable: list[str] = field(default_factory=list)
    failed: dict[str, str] = field(default_factory=dict)  # component -> why the command did not arrive

    def line(self) -> str:
        parts = []
        if self.commanded:
            parts.append("safe state sent to " + ", ".join(
                f"{name} ({', '.join(f'{k}={v:g}' if isinstance(v, float) else f'{k}={v}' for k, v in values.items())})"
                for name, values in self.commanded.items()))
        if self.unreachable:
            parts.append("unreachable: " + ", ".join(self.unreachable))
        if self.failed:
            parts.append("not accepted by: " + ", ".join(f"{n} ({why})" for n, why in self.failed.items()))
        return "; ".join(parts) if parts else "no component has a safe-state input"

    def as_dict(self) -> dict:
        return {"commanded": self.commanded, "unreachable": self.unreachable, "failed": self.failed}


_SETTERS = {"Real": "set_real", "Integer": "set_integer", "Enumeration": "set_integer",
            "Boolean": "set_boolean", "String": "set_string"}
_CASTS = {"Real": float, "Integer": int, "Enumeration": int, "Boolean": bool, "String": str}


def safe_stop(components: Iterable[Component] | Mapping[str, Component], safe_state: SafeState,
              timeout: float = SAFE_CALL_TIMEOUT) -> SafeStopReport:
    """Command the safe state to every reachable component; never raises for a component's failure."""
    if isinstance(components, Mapping):
        components = components.values()
    report = SafeStopReport()
    for component in components:
        if not getattr(component, "reachable", True):
            report.unreachable.append(component.name)
            continue
        wanted = safe_state.for_component(component)
        if not wanted:
            continue
        if hasattr(component, "timeout"):  # a remote component: do not wait long for a dying link
            component.timeout = min(component.timeout, timeout)
        try:
            by_type: dict[str, tuple[list[int], list]] = {}
            for name, value in wanted.items():
                variable = component.variables[name]
                vrs, values = by_type.setdefault(variable.type, ([], []))
                vrs.append(variable.value_reference)
                values.append(_CASTS.get(variable.type, float)(value))
            for type_name, (vrs, values) in by_type.items():
                getattr(component, _SETTERS.get(type_name, "set_real"))(vrs, values)
            flush = getattr(component, "flush", None)
            if flush is not None:
                flush()
        except ComponentError as exc:
            if not getattr(component, "reachable", True):
                report.unreachable.append(component.name)
            else:
                report.failed[component.name] = str(exc)
            continue
        except Exception as exc:  # a broken component must not stop the others from going safe
            report.failed[component.name] = f"{type(exc).__name__}: {exc}"
            continue
        report.commanded[component.name] = wanted
    return report
