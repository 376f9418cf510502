"""The desired end-effector trajectory (its parameters: ssp/controller.ssv, docs/interfaces.md §4).

A straight line from x_start to x_end with the rest-to-rest 7th-order time law

    s(τ) = 35τ⁴ − 84τ⁵ + 70τ⁶ − 20τ⁷,   τ = (t − t_m)/T,

held at x_start before the motion start t_m and at x_end after t_m + T.
s and its first three derivatives are 0 (1 for s at τ = 1) at both ends, so
position, velocity, acceleration and jerk are continuous; the snap jumps at
the ends (s'''' = ±840), which is what a 7th-order law allows.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from ...cosim.errors import UserError

_NAMES = ("x_ee_start", "y_ee_start", "x_ee_end", "y_ee_end", "t_m", "T")

# Coefficients of d^k s / dτ^k in powers τ^0 … τ^7, k = 0 … 4.
_S = np.array([0, 0, 0, 0, 35, -84, 70, -20], dtype=float)
_DERIVATIVES = [_S]
for _ in range(4):
    _DERIVATIVES.append(np.append(_DERIVATIVES[-1][1:] * np.arange(1, 8), 0.0))
_LAW = np.array(_DERIVATIVES)  # shape (5, 8)
_LAW_ROWS = tuple(tuple(float(c) for c in row[::-1]) for row in _LAW)  # highest power first, for Horner


@dataclass(frozen=True)
class TrajectoryParameters:
    """The line's end points [m], the motion start t_m [s] and its duration T [s]."""

    x_start: float
    y_start: float
    x_end: float
    y_end: float
    t_m: float
    T: float

    def __post_init__(self) -> None:
        for name in ("x_start", "y_start", "x_end", "y_end", "t_m", "T"):
            if not math.isfinite(getattr(self, name)):
                raise UserError(f"trajectory parameter {name} is not a finite number")
        if self.T <= 0.0:
            raise UserError(f"trajectory: the motion duration T must be positive, got {self.T}")

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> "TrajectoryParameters":
        """From ``{name: value}`` (names x_ee_start, y_ee_start, x_ee_end, y_ee_end, t_m, T)."""
        missing = [name for name in _NAMES if name not in values]
        if missing:
            raise UserError(f"trajectory: missing parameter(s) {', '.join(missing)}")
        try:
            x0, y0, x1, y1, t_m, T = (float(getattr(values[n], "value", values[n])) for n in _NAMES)
        except (TypeError, ValueError) as exc:
            raise UserError(f"trajectory: bad parameter value ({exc})") from None
        return cls(x0, y0, x1, y1, t_m, T)


def time_law(tau: np.ndarray | float) -> np.ndarray:
    """[s, s', s'', s''', s''''] at τ (derivatives in τ), clamped outside [0, 1].

    Returns shape (5,) + shape(τ): before the motion s = 0, after it s = 1,
    and every derivative 0 outside the open interval.
    """
    tau = np.asarray(tau, dtype=float)
    inside = (tau > 0.0) & (tau < 1.0)
    tc = np.clip(tau, 0.0, 1.0)
    powers = tc[..., None] ** np.arange(8)  # (..., 8)
    values = np.moveaxis(powers @ _LAW.T, -1, 0)  # (5, ...)
    values[1:] = np.where(inside, values[1:], 0.0)
    values[0] = np.where(tau >= 1.0, 1.0, np.where(tau <= 0.0, 0.0, values[0]))
    return values


def _horner(tau):
    """The five rows of the law at τ inside (0, 1) by Horner's rule, for a float or an array of τ
    alike, with the same roundings: what makes a sampled reference the per-instant one to the bit."""
    values = []
    for row in _LAW_ROWS:
        acc = 0.0
        for c in row:
            acc = acc * tau + c
        values.append(acc)
    return values


def _time_law_scalar(tau: float) -> tuple[float, ...]:
    # One time instant, as a controller samples it: plain floats are ~20x faster than numpy here.
    if tau <= 0.0:
        return (0.0, 0.0, 0.0, 0.0, 0.0)
    if tau >= 1.0:
        return (1.0, 0.0, 0.0, 0.0, 0.0)
    return tuple(_horner(tau))


def _time_law_samples(tau: np.ndarray) -> list[np.ndarray]:
    # Many instants, each as _time_law_scalar gives it.
    inside = (tau > 0.0) & (tau < 1.0)
    values = _horner(tau)
    return [np.where(inside, values[0], np.where(tau >= 1.0, 1.0, 0.0)),
            *(np.where(inside, value, 0.0) for value in values[1:])]


class Trajectory:
    """The desired EE motion: ``evaluate(t)`` gives position and its first four time derivatives."""

    def __init__(self, p: TrajectoryParameters) -> None:
        self.parameters = p
        self.start = np.array([p.x_start, p.y_start])
        self.end = np.array([p.x_end, p.y_end])
        self.delta = np.array([p.x_end - p.x_start, p.y_end - p.y_start])
        # d^k/dt^k = (1/T)^k d^k/dτ^k
        self._scale = (1.0 / p.T) ** np.arange(5)

    @property
    def t_end(self) -> float:
        return self.parameters.t_m + self.parameters.T

    def path_parameter(self, t: np.ndarray | float) -> np.ndarray:
        """[s, ṡ, s̈, s⃛, s⁗] in time at t, shape (5,) + shape(t)."""
        t = np.asarray(t, dtype=float)
        law = time_law((t - self.parameters.t_m) / self.parameters.T)
        return law * self._scale.reshape((5,) + (1,) * t.ndim)

    def evaluate(self, t: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(position, velocity, acceleration, jerk, snap), each shape(t) + (2,) [m, m/s, …]."""
        if isinstance(t, float) or np.ndim(t) == 0:  # a controller's sample: np.ndim alone costs ~1 us
            return self._evaluate_scalar(float(t))
        s = self.path_parameter(t)[..., None]  # (5, ..., 1)
        pos = (1.0 - s[0]) * self.start + s[0] * self.end  # exactly the end points when held
        return (pos, s[1] * self.delta, s[2] * self.delta, s[3] * self.delta, s[4] * self.delta)

    def at_samples(self, t: np.ndarray) -> tuple[np.ndarray, ...]:
        """``evaluate`` at each instant of ``t`` (shape (n,)) as one float, to the bit, in one pass
        (a controller's reference at all its samples): (position, ..., snap), each shape (n, 2)."""
        p = self.parameters
        law = _time_law_samples((np.asarray(t, dtype=float) - p.t_m) / p.T)
        return tuple(np.column_stack(pair) for pair in self._motion(law))

    def _evaluate_scalar(self, t: float) -> tuple[np.ndarray, ...]:
        p = self.parameters
        return tuple(np.array(pair) for pair in self._motion(_time_law_scalar((t - p.t_m) / p.T)))

    def _motion(self, law) -> list[tuple]:
        """(x, y) of the position and of its four time derivatives from the time law's five rows (floats,
        or arrays alike): one instant's arithmetic, for one instant or many."""
        p = self.parameters
        x0, y0, x1, y1 = p.x_start, p.y_start, p.x_end, p.y_end
        s = law[0]
        pairs = [((1.0 - s) * x0 + s * x1, (1.0 - s) * y0 + s * y1)]
        dx, dy = x1 - x0, y1 - y0
        scale = 1.0
        for k in range(1, 5):
            scale /= p.T
            pairs.append((law[k] * scale * dx, law[k] * scale * dy))
        return pairs
