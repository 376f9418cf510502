"""The bounds on what any input may make this program allocate, each one overridable.

A hostile or broken input (an archive, a step plan, a grid, a remote message)
must be refused in one line before it is acted on, not discovered by the OS
killing the process. Every bound lives here, once, with the environment
variable that raises or lowers it; ``limit(name)`` reads the variable at each
call, so a child process and a test see the value set for them.
"""
from __future__ import annotations

import os
from dataclasses import dataclass

from .errors import UserError


@dataclass(frozen=True)
class Bound:
    """A size bound: its environment variable, its default and what it counts."""

    env: str
    default: int
    what: str  # for the message: "... is more than the limit of N WHAT"


BOUNDS = {
    # archives (.ssp, .fmu) we extract
    "archive_bytes": Bound("FLEXLAMBDA_MAX_ARCHIVE_BYTES", 2 << 30, "bytes uncompressed"),
    "archive_members": Bound("FLEXLAMBDA_MAX_ARCHIVE_MEMBERS", 100_000, "files"),
    # plans
    "steps": Bound("FLEXLAMBDA_MAX_STEPS", 100_000_000, "communication steps"),
    "record_bytes": Bound("FLEXLAMBDA_MAX_RECORD_BYTES", 1 << 30, "bytes of recorded rows held in memory"),
    "runs": Bound("FLEXLAMBDA_MAX_RUNS", 1_000_000, "runs"),
    # the remote protocol
    "message_bytes": Bound("FLEXLAMBDA_MAX_MESSAGE_BYTES", 16 << 20, "bytes in one message"),
    "message_values": Bound("FLEXLAMBDA_MAX_MESSAGE_VALUES", 1_000_000, "values in one message"),
    "states": Bound("FLEXLAMBDA_MAX_STATES", 1024, "saved FMU states in one session"),
}


def limit(name: str) -> int:
    """The bound ``name`` (its environment variable if set to a positive whole number, else the default)."""
    bound = BOUNDS[name]
    text = os.environ.get(bound.env)
    if text is None or not text.strip():
        return bound.default
    try:
        value = int(text)
    except ValueError:
        raise UserError(f"{bound.env}={text!r} is not a whole number") from None
    if value < 1:
        raise UserError(f"{bound.env}={text!r} must be at least 1")
    return value


def check(name: str, count: int, what: str) -> int:
    """``count`` if within the bound ``name``, else UserError naming ``what`` and the variable to raise it."""
    bound = BOUNDS[name]
    most = limit(name)
    if count > most:
        count = f"{count:.3g}" if isinstance(count, float) else count
        raise UserError(f"{what}: {count} is more than the limit of {most} {bound.what} "
                        f"(set {bound.env} to allow more)")
    return count


def help_text(*names: str) -> str:
    """The bounds ``names`` and their variables, for a command's --help."""
    return "bounds (environment variables): " + "; ".join(
        f"{BOUNDS[n].env}={BOUNDS[n].default} {BOUNDS[n].what}" for n in names)
