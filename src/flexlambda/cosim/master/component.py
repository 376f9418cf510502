"""The one interface behind which every co-simulation component sits.

A component is anything the master can step: a local FMU loaded through
fmpy, an FMU served by another process (``remote://HOST:PORT``), a hardware
stand-in. The master only ever talks to this interface, so it knows nothing
about where a component runs or what it models.

Values travel in batches: one ``get_real``/``set_real`` call per component
and step, with value references resolved once up front.
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Callable, Sequence

if TYPE_CHECKING:
    import numpy as np


@dataclass(frozen=True)
class Variable:
    """One model variable as the master needs to know it."""

    name: str
    value_reference: int
    type: str  # 'Real', 'Integer', 'Boolean', 'String', 'Enumeration'
    causality: str  # 'input', 'output', 'parameter', 'calculatedParameter', 'local', 'independent'
    variability: str = "continuous"
    unit: str | None = None
    start: Any = None


@dataclass
class Capabilities:
    """What an FMU declares it can do, as the master needs it."""

    can_get_and_set_state: bool = False
    can_serialize_state: bool = False
    can_handle_variable_step: bool = True
    fmi_version: str = "2.0"
    # A step the FMU insists on (FMI 3.0 fixedInternalStepSize, or an FMI 2.0
    # DefaultExperiment stepSize of an FMU that cannot vary its step): every
    # communication step must be a whole multiple of it. None: any step.
    fixed_step: float | None = None
    # output name -> names of the inputs it depends on directly (feedthrough);
    # None for an output that declares nothing (treated as full feedthrough).
    output_dependencies: dict[str, list[str] | None] = field(default_factory=dict)


class ComponentError(RuntimeError):
    """A component refused a call or returned an error status."""


@dataclass(frozen=True)
class NativeCalls:
    """The C entry points of a component in this process, for the compiled step loop.

    ``do_step``, ``get_real`` and ``set_real`` are the addresses of the FMI
    functions (fmi2DoStep / fmi2GetReal / fmi2SetReal, or their FMI 3.0
    Float64 counterparts when ``fmi3``) and ``instance`` the instance they take.
    ``fail(call, detail)`` makes the component's ComponentError for a failed
    call and ``label(status)`` names an FMI status.
    """

    instance: int
    do_step: int
    get_real: int
    set_real: int
    fmi3: bool
    fail: Callable[[str, str], ComponentError]
    label: Callable[[int], str]


class Component(ABC):
    """A steppable co-simulation unit with FMI 2.0 co-simulation semantics."""

    name: str
    variables: dict[str, Variable]
    capabilities: Capabilities

    # -- life cycle ---------------------------------------------------------
    @abstractmethod
    def instantiate(self) -> None: ...

    @abstractmethod
    def setup_experiment(self, start_time: float, stop_time: float | None = None,
                         tolerance: float | None = None) -> None: ...

    @abstractmethod
    def enter_initialization_mode(self) -> None: ...

    @abstractmethod
    def exit_initialization_mode(self) -> None: ...

    @abstractmethod
    def do_step(self, current_time: float, step_size: float) -> None:
        """Advance from ``current_time`` by ``step_size``; raise ComponentError on failure."""

    @abstractmethod
    def terminate(self) -> None: ...

    @abstractmethod
    def free(self) -> None: ...

    # -- values (batched) ---------------------------------------------------
    @abstractmethod
    def get_real(self, vrs: Sequence[int]) -> list[float]: ...

    @abstractmethod
    def set_real(self, vrs: Sequence[int], values: Sequence[float]) -> None: ...

    @abstractmethod
    def get_integer(self, vrs: Sequence[int]) -> list[int]: ...

    @abstractmethod
    def set_integer(self, vrs: Sequence[int], values: Sequence[int]) -> None: ...

    @abstractmethod
    def get_boolean(self, vrs: Sequence[int]) -> list[bool]: ...

    @abstractmethod
    def set_boolean(self, vrs: Sequence[int], values: Sequence[bool]) -> None: ...

    @abstractmethod
    def get_string(self, vrs: Sequence[int]) -> list[str]: ...

    @abstractmethod
    def set_string(self, vrs: Sequence[int], values: Sequence[str]) -> None: ...

    # -- prepared batches (the step loop's path) ----------------------------
    # The master asks once per connection set for a reader/writer over fixed
    # value references and then calls it every step. These defaults go through
    # get_real/set_real; a component can override them with something cheaper
    # (LocalFMU calls the C function with buffers built once).
    def real_reader(self, vrs: Sequence[int]) -> Callable[[], "np.ndarray"]:
        import numpy as np
        vrs = list(vrs)
        return lambda: np.asarray(self.get_real(vrs), dtype=float)

    def real_writer(self, vrs: Sequence[int]) -> Callable[["np.ndarray"], None]:
        vrs = list(vrs)
        return lambda values: self.set_real(vrs, [float(v) for v in values])

    def native_calls(self) -> NativeCalls | None:
        """The C functions the compiled loop may call directly; None (the default): go through Python."""
        return None

    # -- state (rollback) ---------------------------------------------------
    def get_state(self) -> Any:
        raise ComponentError(f"{self.name}: cannot get its state (canGetAndSetFMUstate is false)")

    def set_state(self, state: Any) -> None:
        raise ComponentError(f"{self.name}: cannot set its state (canGetAndSetFMUstate is false)")

    def free_state(self, state: Any) -> None:
        pass

    def serialize_state(self, state: Any) -> bytes:
        raise ComponentError(f"{self.name}: cannot serialize its state (canSerializeFMUstate is false)")

    def deserialize_state(self, data: bytes) -> Any:
        raise ComponentError(f"{self.name}: cannot deserialize a state (canSerializeFMUstate is false)")
