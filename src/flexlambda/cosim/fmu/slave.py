"""A pythonfmu slave base class that saves its complete state and never lets an exception escape.

pythonfmu's own ``Fmi2Slave`` saves only the registered variables as its FMU
state (and serializes it as JSON, which cannot hold numpy arrays). A plant
that integrates its dynamics inside ``do_step`` has more state than that: the
integrator, observer and bristle states, time, the held inputs. A subclass of
``StatefulSlave`` names that state in ``state_attributes``; get/set state then
deep-copies every registered variable and every such attribute, and
serialization pickles the lot (numpy arrays and floats only on the way back).

The class also carries the declarations the builder writes into
modelDescription.xml: ``units``, ``output_dependencies`` and the capability
flags, so one place says what the FMU is.

Exceptions: pythonfmu 0.7.0's C wrapper releases the slave's Python objects
when a call raises and releases them again in fmi2FreeInstance (a double
``Py_DECREF`` of the instance, its class and its log queue), which corrupts
the heap and aborts the host later, often at exit. So inside an FMU every FMI
entry point of a ``StatefulSlave`` catches the exception, logs it with status
error through the FMU's logger and reports the failure the only way the
wrapper allows without raising: ``do_step`` returns False (fmi2Discard), and
after any failure every later ``do_step`` does too. Outside an FMU (at build
time, in tests) exceptions propagate as usual.

Batched reals: pythonfmu's get_real/set_real call one getter or setter per
value reference, several microseconds per call for a dozen variables, paid
at every communication step. An adapter that keeps its real inputs or
outputs in a flat list registers them with ``register_real_slots``; a batch
of value references that all live in one such list then costs one slice or
one ``itemgetter`` call. Every variable keeps its getter and setter, so the
mixed batches, the saved state and the builder see no difference.

Cost per call: a master repeats the same batches at every step, so get_real
and set_real first compare the value references with those of the previous
call and reuse its plan; hosted, a batch of a whole slot list in order is
the list itself (get) or replaces it (set: the C wrapper passes a fresh
list). These two methods catch their exceptions themselves and do_step has
one wrapper for its guard and its time keeping: each Python frame between
the C wrapper and the adapter costs about what the fast path costs. An
output list that every step assigns anew is best a
:class:`computed_until_assigned` attribute: a plain attribute read once a
step has assigned it, computed before (initialization mode).

Hosted, the whole-list batch then goes one step further: the C extension
``_batch_calls`` (cosim/pythonfmu_compat/kernel/batch_calls.c) binds a get_real or set_real to
that batch and puts it into the instance's ``__dict__``, where the C
wrapper's lookup by name finds it first. It hands out or replaces the list
without a Python frame, and sends every other call to the method here. That
puts our side of a call at the wrapper's floor: what remains of a get or set
is pythonfmu's (``python bench/bench_fmu_calls.py``). Without the extension
(not built, or another platform) the same path runs in Python.
"""
from __future__ import annotations

import collections
import copy
import functools
import io
import operator
import pickle
import traceback
from typing import Any, Callable, ClassVar, Sequence

from pythonfmu import Fmi2Slave, Real
from pythonfmu.enums import Fmi2Status, Fmi2Variability

from ..pythonfmu_compat.wrapper_guard import release_at_exit

try:
    from ..pythonfmu_compat import _batch_calls  # cosim/pythonfmu_compat/kernel/batch_calls.c; optional, see the module doc
except ImportError:
    _batch_calls = None

# FMI entry points that the C wrapper calls on the instance, with the value
# each returns when it failed.
_ENTRY_POINTS: dict[str, Callable[..., Any]] = {
    "setup_experiment": lambda *a: None,
    "enter_initialization_mode": lambda *a: None,
    "exit_initialization_mode": lambda *a: None,
    "do_step": lambda *a: False,
    "terminate": lambda *a: None,
    "get_real": lambda vrs: [0.0] * len(vrs),
    "get_integer": lambda vrs: [0] * len(vrs),
    "get_boolean": lambda vrs: [False] * len(vrs),
    "get_string": lambda vrs: [""] * len(vrs),
    "set_real": lambda *a: None,
    "set_integer": lambda *a: None,
    "set_boolean": lambda *a: None,
    "set_string": lambda *a: None,
    "_get_fmu_state": lambda *a: None,
    "_set_fmu_state": lambda *a: None,
}


def _guard(name: str, method: Callable) -> Callable:
    """``method`` with its exceptions caught and logged when hosted (see the module doc)."""
    failed_result = _ENTRY_POINTS[name]

    @functools.wraps(method)
    def guarded(self, *args):
        try:
            return method(self, *args)
        except Exception as exc:  # everything: nothing may reach the C wrapper (see module doc)
            if not self._hosted:
                raise
            self._record_failure(name, exc)
            return failed_result(*args)

    guarded.__fmi_guarded__ = True
    return guarded


def _guard_step(step: Callable) -> Callable:
    """``do_step`` guarded like every entry point, keeping ``self.time`` at the end of the last
    successful step (it is part of the state); one wrapper frame, as it runs at every step."""

    @functools.wraps(step)
    def do_step(self, current_time: float, step_size: float):
        if self._failure is not None:
            self.log(f"{self.instance_name}: cannot step after an earlier failure: {self._failure}",
                     Fmi2Status.error)
            return False
        try:
            ok = step(self, current_time, step_size)
            if ok:
                self.time = current_time + step_size
            return ok
        except Exception as exc:  # everything: nothing may reach the C wrapper (see module doc)
            if not self._hosted:
                raise
            self._record_failure("do_step", exc)
            return False

    do_step.__fmi_guarded__ = True
    return do_step


def _attribute(owner: Any, path: str) -> Any:
    for part in path.split("."):
        owner = getattr(owner, part)
    return owner


def _set_attribute(owner: Any, path: str, value: Any) -> None:
    *parents, last = path.split(".")
    for part in parents:
        owner = getattr(owner, part)
    setattr(owner, last, value)


class computed_until_assigned:
    """An attribute computed by the decorated method until a value is assigned to it.

    For an output list that a step assigns (``self.output_values = [...]``)
    but that must be computed when asked for before any step (initialization
    mode): once assigned, reading it is a plain attribute read, the cheapest a
    batched get can have (a property costs a call at every read); ``del
    self.output_values`` returns to computing. It is a non-data descriptor:
    the instance's own value, once there, takes precedence.
    """

    def __init__(self, compute: Callable[[Any], Any]):
        self._compute = compute
        self.__doc__ = compute.__doc__

    def __get__(self, instance, owner=None):
        return self if instance is None else self._compute(instance)


# Batches of value references remembered per slave (a master asks for the same few at every step).
_MAX_PLANS = 64


class _StateUnpickler(pickle.Unpickler):
    """Unpickles plain data and numpy arrays only: a state blob is data, never code.

    Nothing it builds may be larger than the blob itself: the few callables a
    state needs are checked, so a blob of a few bytes cannot ask for gigabytes
    (``bytes(10**9)``, an empty array of a huge shape). Plain containers come
    from pickle's own opcodes, which read every element from the blob.
    """

    def __init__(self, data: bytes):
        super().__init__(io.BytesIO(data))
        self._budget = len(data)

    def _fits(self, nbytes: int, what: str) -> None:
        if not 0 <= nbytes <= self._budget:
            raise pickle.UnpicklingError(f"a saved FMU state of {self._budget} bytes asks for {what} of "
                                         f"{nbytes} bytes")

    def find_class(self, module: str, name: str):
        if module == "builtins" and name in ("complex", "slice", "range"):  # no allocation of their own
            return super().find_class(module, name)
        if module == "collections" and name == "OrderedDict":
            def ordered_dict(*args):
                if args:  # pickle sends its items as opcodes; an argument could be an endless iterable
                    raise pickle.UnpicklingError("a saved FMU state asks for an OrderedDict built from an "
                                                 "argument")
                return collections.OrderedDict()
            return ordered_dict
        top = module.split(".")[0]
        if top != "numpy" or name not in {"_reconstruct", "ndarray", "dtype", "scalar", "_frombuffer"}:
            raise pickle.UnpicklingError(f"a saved FMU state may not contain {module}.{name}")
        found = super().find_class(module, name)
        if name == "dtype":
            def dtype(*args):
                made = found(*args)
                self._fits(made.itemsize, "a data type")
                return made
            return dtype
        if name == "scalar":
            def scalar(dtype, *args):
                self._fits(getattr(dtype, "itemsize", -1), "a scalar")
                return found(dtype, *args)
            return scalar
        if name == "_reconstruct":
            def reconstruct(subtype, shape, dtype, *args):
                import numpy

                self._fits(int(numpy.prod(shape, dtype=object)) * numpy.dtype(dtype).itemsize, "an array")
                return found(subtype, shape, dtype, *args)
            return reconstruct
        return found  # ndarray (a class for _reconstruct), _frombuffer (a view of the blob's bytes)


class StatefulSlave(Fmi2Slave):
    """Fmi2Slave with complete get/set/serialize state and FMI declarations for the builder."""

    # -- declarations read by flexlambda.cosim.fmu.builder ------------------------
    # variable name -> unit (every Real needs one; see flexlambda.cosim.units)
    units: ClassVar[dict[str, str]] = {}
    # output name -> the inputs it depends on directly; [] = no direct feedthrough.
    # An output left out is written without `dependencies` (FMI: depends on all inputs).
    output_dependencies: ClassVar[dict[str, list[str]]] = {}
    # output name -> knowns it depends on during initialization; when an output is
    # left out, its output dependencies plus every parameter are written.
    initial_dependencies: ClassVar[dict[str, list[str]]] = {}
    # attributes (dotted paths allowed) holding internal state that is not a registered variable
    state_attributes: ClassVar[tuple[str, ...]] = ()
    can_handle_variable_step: ClassVar[bool] = True
    can_get_and_set_state: ClassVar[bool] = True
    can_serialize_state: ClassVar[bool] = True

    # Class defaults, so a guard that runs before __init__ has set them finds them.
    _hosted = False
    _failure: str | None = None

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        # Guard the entry points a subclass redefines, so no adapter can forget it.
        for name in _ENTRY_POINTS:
            method = cls.__dict__.get(name)
            if callable(method) and not getattr(method, "__fmi_guarded__", False):
                setattr(cls, name, _guard_step(method) if name == "do_step" else _guard(name, method))

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        # Only pythonfmu's C wrapper passes `logger`; the builder and tests do not.
        self._hosted = "logger" in kwargs
        if self._hosted:
            release_at_exit(self.resources)  # pythonfmu's exit-time bug in any Python host (wrapper_guard, 4)
        self._failure = None
        self.time = 0.0
        self._real_slots: dict[int, tuple[str, int]] = {}  # value reference -> (list attribute, index)
        self._slot_sizes: dict[str, int] = {}  # list attribute -> how many variables live in it
        # batch -> plan: a function, or (hosted) the name of the slot list that is the whole batch
        self._real_reads: dict[tuple, Callable[[], list] | str] = {}
        self._real_writes: dict[tuple, Callable[[Sequence[float]], None] | str] = {}
        # The last batches of get_real / set_real and their plans: a master repeats its batches
        # at every step, and a list comparison is the cheapest way to recognize one. Hosted,
        # the last batch that is a whole slot list has a slot of its own, without a plan call.
        self._read_vrs: list[int] | None = None
        self._read: Callable[[], list] | None = None
        self._whole_read_vrs: list[int] | None = None
        self._whole_read = ""
        self._write_vrs: list[int] | None = None
        self._write: Callable[[Sequence[float]], None] | None = None
        self._whole_write_vrs: list[int] | None = None
        self._whole_write = ""

    # -- batched real values --------------------------------------------------
    def register_real_slots(self, attribute: str, variables: Sequence[Real], *, writable: bool = False) -> None:
        """Register Reals whose values are ``getattr(self, attribute)[i]``, i their position in ``variables``.

        The attribute holds a list of as many floats (or is a property or a
        :class:`computed_until_assigned` that returns one); one call per
        attribute. ``writable`` variables are set by storing into that list,
        with no other effect, so use it for inputs, never for parameters whose
        change must be noticed; their attribute must be a plain one, because a
        hosted set of the whole list in order replaces the list.

        Hosted, a get of the whole list in order returns the list itself,
        not a copy (the C wrapper only reads it): an adapter that changes its
        outputs assigns a new list rather than changing the old one in place.
        """
        if writable and isinstance(getattr(type(self), attribute, None), property):
            raise TypeError(f"{attribute}: writable real slots live in a plain attribute, not a property")
        if attribute in self._slot_sizes:
            raise ValueError(f"{attribute}: its real slots are registered already")
        for index, var in enumerate(variables):
            if not isinstance(var, Real):
                raise TypeError(f"{var.name}: only Real variables live in a real slot")
            var.getter = lambda index=index: getattr(self, attribute)[index]
            var.setter = ((lambda value, index=index: getattr(self, attribute).__setitem__(index, value))
                          if writable else None)
            self.register_variable(var)
            self._real_slots[var.value_reference] = (attribute, index)
        self._slot_sizes[attribute] = len(variables)

    def _real_variable(self, vr: int):
        var = self.vars[vr]
        if not isinstance(var, Real):
            raise TypeError(f"Variable with valueReference={vr} is not of type Real!")
        return var

    def _slice_of_one_list(self, key: tuple) -> tuple[str, list[int]] | None:
        """(attribute, indices) when every value reference of ``key`` lives in the same slot list."""
        slots = [self._real_slots.get(vr) for vr in key]
        if not slots or any(slot is None or slot[0] != slots[0][0] for slot in slots):
            return None
        return slots[0][0], [slot[1] for slot in slots]

    def _whole_list(self, key: tuple) -> str | None:
        """The attribute when ``key`` is all of one slot list, in order."""
        found = self._slice_of_one_list(key)
        if found is None or found[1] != list(range(self._slot_sizes[found[0]])):
            return None
        return found[0]

    def _real_read_plan(self, key: tuple) -> Callable[[], list] | str:
        """A function returning the values of ``key``, or (hosted) the name of the list that is them."""
        if self._hosted:
            whole = self._whole_list(key)
            if whole is not None:
                return whole
        found = self._slice_of_one_list(key)
        if found is None:
            getters = [self._real_variable(vr).getter for vr in key]
            return lambda: [float(get()) for get in getters]
        attribute, indices = found
        first, n = indices[0], len(indices)
        if indices == list(range(first, first + n)):
            def read() -> list:
                values = getattr(self, attribute)[first:first + n]
                return values if type(values) is list else list(values)
            return read
        pick = operator.itemgetter(*indices)
        if n == 1:
            return lambda: [pick(getattr(self, attribute))]
        return lambda: list(pick(getattr(self, attribute)))

    def _real_write_plan(self, key: tuple) -> Callable[[Sequence[float]], None] | str:
        """A function storing the values of ``key``, or (hosted) the name of the list they replace."""
        found = self._slice_of_one_list(key)
        setters = [self._real_variable(vr).setter for vr in key]
        if found is None or any(setter is None for setter in setters):
            def write_each(values) -> None:
                for set_value, value in zip(setters, values):
                    set_value(value)
            return write_each
        if self._hosted:
            whole = self._whole_list(key)
            if whole is not None:
                return whole
        attribute, indices = found
        first, n = indices[0], len(indices)
        contiguous = indices == list(range(first, first + n))

        def write(values) -> None:
            target = getattr(self, attribute)
            if contiguous and len(values) == n:
                target[first:first + n] = values
            else:
                for index, value in zip(indices, values):
                    target[index] = value
        return write

    def get_real(self, vrs: Sequence[int]) -> list[float]:
        try:
            if type(vrs) is list:
                if vrs == self._whole_read_vrs:
                    values = getattr(self, self._whole_read)
                    return values if type(values) is list else list(values)
                if vrs == self._read_vrs:
                    return self._read()
            return self._read_batch(vrs)
        except Exception as exc:  # everything: nothing may reach the C wrapper (see module doc)
            if not self._hosted:
                raise
            self._record_failure("get_real", exc)
            return [0.0] * len(vrs)

    def _read_batch(self, vrs: Sequence[int]) -> list[float]:
        """get_real of a batch other than the last ones: through its plan, which becomes the last one."""
        key = tuple(vrs)
        plan = self._real_reads.get(key)
        if plan is None:
            plan = self._real_read_plan(key)
            if len(self._real_reads) >= _MAX_PLANS:
                self._real_reads.clear()  # a host with ever new batches: bounded memory, fresh plans
            self._real_reads[key] = plan
        if type(plan) is str:
            self._whole_read_vrs, self._whole_read = list(key), plan
            self._bind_in_c("get", key, plan)
            values = getattr(self, plan)
            return values if type(values) is list else list(values)
        self._read_vrs, self._read = list(key), plan
        return plan()

    def set_real(self, vrs: Sequence[int], values: Sequence[float]) -> None:
        try:
            if type(vrs) is list:
                if vrs == self._whole_write_vrs and type(values) is list:
                    # Only the C wrapper calls a hosted slave: it builds the two lists from one
                    # count, new at every call, and keeps no reference to them.
                    setattr(self, self._whole_write, values)
                    return
                if vrs == self._write_vrs:
                    self._write(values)
                    return
            self._write_batch(vrs, values)
        except Exception as exc:  # everything: nothing may reach the C wrapper (see module doc)
            if not self._hosted:
                raise
            self._record_failure("set_real", exc)

    def _write_batch(self, vrs: Sequence[int], values: Sequence[float]) -> None:
        """set_real of a batch other than the last ones: through its plan, which becomes the last one."""
        key = tuple(vrs)
        plan = self._real_writes.get(key)
        if plan is None:
            plan = self._real_write_plan(key)
            if len(self._real_writes) >= _MAX_PLANS:
                self._real_writes.clear()
            self._real_writes[key] = plan
        if type(plan) is str:
            self._whole_write_vrs, self._whole_write = list(key), plan
            self._bind_in_c("set", key, plan)
            if len(values) != len(key):
                raise ValueError(f"set_real: {len(values)} values for {len(key)} value references")
            setattr(self, plan, values if type(values) is list else list(values))
            return
        self._write_vrs, self._write = list(key), plan
        plan(values)

    def _bind_in_c(self, kind: str, key: tuple, attribute: str) -> None:
        """Hosted: this whole-list batch's get_real or set_real in C from now on (see the module doc)."""
        name = kind + "_real"
        method = getattr(StatefulSlave, name)
        if _batch_calls is not None and getattr(type(self), name) is method:  # unless a subclass overrides it
            setattr(self, name, _batch_calls.bind(kind, key, self, attribute, method))

    # get_real and set_real catch their own exceptions: a wrapper frame costs as much as the
    # fast path itself, and they run several times per step.
    get_real.__fmi_guarded__ = True
    set_real.__fmi_guarded__ = True

    def _record_failure(self, entry_point: str, exc: BaseException) -> None:
        where = traceback.extract_tb(exc.__traceback__)[-1]
        self._failure = f"{entry_point}: {type(exc).__name__}: {exc} ({where.filename}:{where.lineno})"
        self.log(f"{self.instance_name}: {self._failure}", Fmi2Status.error)

    def setup_experiment(self, start_time: float, stop_time: float | None = None,
                         tolerance: float | None = None):
        self.time = start_time

    # -- state ----------------------------------------------------------------
    def _get_fmu_state(self) -> dict[str, Any]:
        state: dict[str, Any] = {"time": float(self.time)}
        for var in self.vars.values():
            if var.setter is not None and var.variability != Fmi2Variability.constant:
                state["var:" + var.name] = copy.deepcopy(var.getter())
        for path in self.state_attributes:
            state["attr:" + path] = copy.deepcopy(_attribute(self, path))
        return state

    def _set_fmu_state(self, state: dict[str, Any]) -> None:
        if not isinstance(state, dict) or "time" not in state:
            raise ValueError("not an FMU state of this slave")
        by_name = {var.name: var for var in self.vars.values()}
        # Variables first (their setters may rebuild objects), then the internal
        # state, which has the last word.
        for key, value in state.items():
            if key.startswith("var:"):
                by_name[key[4:]].setter(copy.deepcopy(value))
        for key, value in state.items():
            if key.startswith("attr:"):
                _set_attribute(self, key[5:], copy.deepcopy(value))
        self.time = state["time"]

    @staticmethod
    def _fmu_state_to_bytes(state: dict[str, Any]) -> bytes:
        try:
            return pickle.dumps(state, protocol=pickle.HIGHEST_PROTOCOL)
        except Exception:  # see the module doc: an exception here would reach the C wrapper
            return b""

    @staticmethod
    def _fmu_state_from_bytes(data: bytes) -> dict[str, Any] | None:
        try:
            return _StateUnpickler(data).load()
        except Exception:  # set state then fails with a logged reason
            return None


# The base class's own entry points are guarded too (do_step is the subclass's).
for _name in _ENTRY_POINTS:
    _method = StatefulSlave.__dict__.get(_name)
    if _name == "do_step" or getattr(_method, "__fmi_guarded__", False):
        continue
    setattr(StatefulSlave, _name, _guard(_name, _method if _method is not None else getattr(Fmi2Slave, _name)))

