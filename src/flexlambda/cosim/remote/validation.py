"""What a server checks in a request before it acts on any of it.

A server faces whatever reaches its port: a master with a bug, a fuzzer, an
attacker. A served FMU trusts its caller (a C FMU indexes its arrays with the
value references it is given), so nothing reaches the component that has not
been checked here first:

- shape and types: a list of calls, each ``[name, args...]`` with the
  arguments that call takes (numbers finite where a time is meant, value
  references that are whole numbers, values of the variable's type, lists of
  equal length), and no deeper nesting than that;
- sizes: calls and values per message (``limits``), saved states per session,
  and the calls with large answers (a description, a state's bytes) few;
- value references: each one names a variable of the call's type;
- FMI call order: instantiate before anything else, set-up and initialization
  before stepping, nothing after free but a new instantiate.

``ProtocolError`` is a message that is not a request at all (the master's link
is then of no use); ``CallRefused`` a well-formed call that may not run now.
"""
from __future__ import annotations

import math
from typing import Any, Mapping

from ..limits import limit
from ..master.component import Variable
from .protocol import CALLS, MAX_BLOBS, ProtocolError

_INT32 = (-(1 << 31), (1 << 31) - 1)
MAX_TEXT = 1 << 20  # characters in one string value
MAX_CALLS = 4096  # in one request (a master batches a step's few set/do_step/get calls)

_TYPES = {"real": ("Real",), "integer": ("Integer", "Enumeration"), "boolean": ("Boolean",),
          "string": ("String",)}

# The FMI life cycle as the server tracks it; a call's allowed phases.
NONE, INSTANTIATED, INITIALIZING, STEPPING, TERMINATED = ("not instantiated", "instantiated",
                                                          "in initialization mode", "stepping", "terminated")
_LIVE = (INSTANTIATED, INITIALIZING, STEPPING, TERMINATED)
_ALLOWED = {
    "describe": None, "free": None,  # any time
    "instantiate": (NONE,),
    "setup_experiment": (INSTANTIATED,),
    "enter_initialization_mode": (INSTANTIATED,),
    "exit_initialization_mode": (INITIALIZING,),
    "do_step": (STEPPING,),
    "terminate": _LIVE,
}
_NEXT = {"instantiate": INSTANTIATED, "enter_initialization_mode": INITIALIZING,
         "exit_initialization_mode": STEPPING, "terminate": TERMINATED, "free": NONE}


class CallRefused(ValueError):
    """A well-formed call that may not run: an unknown value reference, the wrong moment."""


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _time(value: Any, what: str, *, optional: bool = False, positive: bool = False,
          non_negative: bool = False) -> None:
    if value is None and optional:
        return
    if not _is_number(value) or not math.isfinite(value):
        raise ProtocolError(f"{what} must be a finite number")
    if positive and not value > 0:
        raise ProtocolError(f"{what} must be positive")
    if non_negative and value < 0:
        raise ProtocolError(f"{what} must not be negative")


def _whole(value: Any, what: str) -> None:
    if not isinstance(value, int) or isinstance(value, bool):
        raise ProtocolError(f"{what} must be a whole number")


def _value_ok(kind: str, value: Any) -> bool:
    if kind == "real":
        return _is_number(value)
    if kind == "integer":
        return isinstance(value, int) and not isinstance(value, bool) and _INT32[0] <= value <= _INT32[1]
    if kind == "boolean":
        return isinstance(value, bool)
    return isinstance(value, str) and len(value) <= MAX_TEXT


class RequestChecker:
    """Checks the calls of one session against the component's variables and the FMI life cycle."""

    def __init__(self, variables: Mapping[str, Variable]):
        self._vrs = {kind: frozenset(v.value_reference for v in variables.values() if v.type in types)
                     for kind, types in _TYPES.items()}
        self.phase = NONE

    def reset(self) -> None:
        self.phase = NONE

    # -- the message as a whole ---------------------------------------------
    @staticmethod
    def calls(body: dict) -> list[list]:
        """The calls of a request body, their shape checked (not yet their arguments)."""
        calls = body.get("calls")
        if not isinstance(calls, list) or not calls:
            raise ProtocolError("the request holds no list of calls")
        if len(calls) > MAX_CALLS:
            raise ProtocolError(f"the request holds {len(calls)} calls, more than the limit of {MAX_CALLS}")
        for call in calls:
            if not isinstance(call, list) or not call or not isinstance(call[0], str):
                raise ProtocolError("every call must be a list starting with its name")
            if call[0] not in CALLS:
                raise ProtocolError(f"unknown call {call[0][:40]!r}")
        # the calls whose answers are large come alone (a description) or few (a state's bytes)
        names = [call[0] for call in calls]
        if "describe" in names and len(calls) > 1:
            raise ProtocolError("describe must be the only call of its request")
        if names.count("serialize_state") > MAX_BLOBS:
            raise ProtocolError(f"more than {MAX_BLOBS} serialize_state calls in one request")
        values = sum(len(arg) for call in calls for arg in call[1:] if isinstance(arg, list))
        if values > limit("message_values"):
            raise ProtocolError(f"the request holds {values} values, more than the limit of "
                                f"{limit('message_values')}")
        return calls

    # -- one call -------------------------------------------------------------
    def check(self, op: str, args: list, states: int) -> None:
        """Raise ProtocolError for malformed arguments, CallRefused for a call that may not run now."""
        self._arguments(op, args)
        allowed = _ALLOWED.get(op, _LIVE)
        if allowed is not None and self.phase not in allowed:
            raise CallRefused(f"{op} is not allowed now (the component is {self.phase})")
        kind = op.partition("_")[2]
        if op.startswith(("get_", "set_")) and kind in self._vrs:
            unknown = [vr for vr in args[0] if vr not in self._vrs[kind]]
            if unknown:
                raise CallRefused(f"{op}: no {_TYPES[kind][0]} variable with value reference {unknown[0]}")
        if op in ("get_state", "deserialize_state") and states >= limit("states"):
            raise CallRefused(f"{op}: {states} saved states already (free some first)")

    def done(self, op: str) -> None:
        """A call succeeded: move along the life cycle."""
        if op in _NEXT:
            self.phase = _NEXT[op]

    @staticmethod
    def _arguments(op: str, args: list) -> None:
        n = len(args)
        if op == "setup_experiment":
            if not 1 <= n <= 3:
                raise ProtocolError("setup_experiment takes a start time, a stop time and a tolerance")
            _time(args[0], "the start time")
            if n > 1:
                _time(args[1], "the stop time", optional=True)
            if n > 2:
                _time(args[2], "the tolerance", optional=True, positive=True)
            return
        if op == "do_step":
            if n != 2:
                raise ProtocolError("do_step takes a time and a step size")
            _time(args[0], "the time")
            _time(args[1], "the step size", non_negative=True)
            return
        if op.startswith(("get_", "set_")) and op.partition("_")[2] in _TYPES:
            kind = op.partition("_")[2]
            if n != (1 if op.startswith("get_") else 2):
                raise ProtocolError(f"{op} takes value references" + ("" if op.startswith("get_") else " and values"))
            if not isinstance(args[0], list) or not all(
                    isinstance(vr, int) and not isinstance(vr, bool) for vr in args[0]):
                raise ProtocolError(f"{op}: the value references must be a list of whole numbers")
            if op.startswith("set_"):
                if not isinstance(args[1], list) or len(args[1]) != len(args[0]):
                    raise ProtocolError(f"{op}: as many values as value references are needed")
                if not all(_value_ok(kind, value) for value in args[1]):
                    raise ProtocolError(f"{op}: every value must be a {_TYPES[kind][0]}")
            return
        if op in ("set_state", "free_state", "serialize_state"):
            if n != 1:
                raise ProtocolError(f"{op} takes a state handle")
            _whole(args[0], f"{op}: the state handle")
            return
        if op == "deserialize_state":
            if n != 1 or not isinstance(args[0], bytes):
                raise ProtocolError("deserialize_state takes one binary frame")
            return
        if n:
            raise ProtocolError(f"{op} takes no arguments")
