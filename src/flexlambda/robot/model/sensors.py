"""The robot's sensors: two drive encoders and two strain-gauge sets on the long link.

The real robot (the paper, section 2) measures the carts' positions and
velocities with optical encoders and the long link's deformation with two
full-bridge strain-gauge sets; nothing else. :class:`SensorModel` turns the
plant's true state into these six channels,

    y = [enc_s1, enc_s2, enc_v1, enc_v2, gauge1, gauge2]   [m, m, m/s, m/s, 1, 1]

- ``enc_s*``: the cart position rounded to the encoder resolution r
  (default 1 µm);
- ``enc_v*``: the cart velocity rounded to r / T_v, what counting the
  encoder over a window T_v gives (default 1 ms, so 1 mm/s);
- ``gauge*``: the surface strain (h/2) Σ φ_i''(ξ_g) qe_i at the gauge plus
  Gaussian noise of RMS ``strain_noise`` (default 0.5 µstrain), white
  between readings. Gauge 1 sits at ``xi_gauge`` (robot.ssv, the plant's
  ``strain`` output), gauge 2 at ``xi_gauge2`` (sensors.ssv, default
  0.34 m, docs/model.md §2 says why);
- an optional delay: a reading at t reports what the sensors saw at
  t - ``measurement_delay`` (0 or a multiple of the reading interval).

The noise is a function of (``noise_seed``, channel, the reading time in
whole microseconds) alone, a counter-based generator: a run is reproducible,
a co-simulation and the monolithic reference that read at the same instants
see the same noise, and a rollback through get/set state replays it without
a generator state to save. The delay's history is the model's only state.

The plant FMU and the monolithic reference both read their sensors through
this class (parameters: ssp/sensors.ssv, bound to the plant and to the
controller, whose estimator needs to know its sensors).
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Mapping

import numpy as np

from ...cosim.errors import UserError
from .beam import Strip, StripFE

CHANNELS = (("enc_s1", "m"), ("enc_s2", "m"), ("enc_v1", "m/s"), ("enc_v2", "m/s"), ("gauge1", "1"),
            ("gauge2", "1"))

_MASK = (1 << 64) - 1


@dataclass(frozen=True)
class SensorParameters:
    """The sensors of the robot (SI units); zero resolution or noise is an ideal channel."""

    encoder_resolution: float  # [m]
    encoder_velocity_window: float  # [s]: velocity resolution = encoder_resolution / window
    strain_noise: float  # RMS [1]
    noise_seed: int
    measurement_delay: float  # [s]
    xi_gauge2: float  # [m] along the long link

    @classmethod
    def from_mapping(cls, params: Mapping) -> "SensorParameters":
        try:
            p = cls(float(params["encoder_resolution"]), float(params["encoder_velocity_window"]),
                    float(params["strain_noise"]), int(params["noise_seed"]), float(params["measurement_delay"]),
                    float(params["xi_gauge2"]))
        except KeyError as exc:
            raise UserError(f"sensors: missing parameter {exc.args[0]}") from None
        for name in ("encoder_resolution", "strain_noise", "measurement_delay"):
            if not (getattr(p, name) >= 0 and math.isfinite(getattr(p, name))):
                raise UserError(f"sensors: {name} must be a finite number >= 0, got {getattr(p, name)}")
        if not p.encoder_velocity_window > 0:
            raise UserError(f"sensors: encoder_velocity_window must be positive, got {p.encoder_velocity_window}")
        return p

    @property
    def velocity_resolution(self) -> float:
        return self.encoder_resolution / self.encoder_velocity_window


def gauge_coefficients(params: Mapping, n_modes: int | None = None) -> np.ndarray:
    """Strain per unit modal coordinate at the two gauges, (2, n): row g is (h/2) φ_i''(ξ_g).

    ``params`` holds the robot's parameters (robot.ssv) and ``xi_gauge2``;
    the modes are the plant's (model/beam.py, tip-normalized).
    """
    n = int(n_modes if n_modes is not None else params["n_modes"])
    strip = Strip.from_parameters(params)
    length = float(params["L1"])
    positions = (float(params["xi_gauge"]), float(params["xi_gauge2"]))
    for xi in positions:
        if not 0.0 < xi < length:
            raise UserError(f"sensors: a gauge at {xi} m is not on the long link (0 < xi < {length} m)")
    fe = StripFE(strip, int(params["n_elements"]))
    _, shapes = fe.modes(n)
    return np.vstack([0.5 * strip.thickness * fe.curvature(shapes, xi) for xi in positions])


def _mix(x: int) -> int:
    """splitmix64's finalizer: a bijection on 64-bit integers that scrambles every bit."""
    x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9 & _MASK
    x = (x ^ (x >> 27)) * 0x94D049BB133111EB & _MASK
    return x ^ (x >> 31)


def gaussian(seed: int, channel: int, tick: int) -> float:
    """A standard normal number determined by (seed, channel, tick) alone (Box-Muller on two hashes)."""
    base = _mix((seed & _MASK) ^ 0x9E3779B97F4A7C15)
    key = _mix(base ^ (((tick & 0xFFFFFFFFFFFF) << 8) | (channel & 0xFF)))
    u1 = ((key >> 11) + 1) * 2.0 ** -53  # (0, 1]
    u2 = (_mix(key ^ 0xD1B54A32D192ED03) >> 11) * 2.0 ** -53
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)


class SensorModel:
    """The six sensor channels of a plant state; see the module docstring.

    Parameters
    ----------
    params : the robot's parameters (robot.ssv) with the sensors' (sensors.ssv)
    n_modes : the plant's number of elastic modes (default ``params['n_modes']``)

    :meth:`read` takes the full coordinates q, q' (nq = 4 + n each) at time t.
    """

    def __init__(self, params: Mapping, n_modes: int | None = None):
        self.p = SensorParameters.from_mapping(params)
        self.gauges = gauge_coefficients(params, n_modes)
        self.n = self.gauges.shape[1]
        self._history: deque = deque()  # (tick, reading), oldest first, for the delay

    def ideal(self, q, qd) -> list[float]:
        """The channels of (q, q') without quantization, noise or delay."""
        eps = self.gauges @ np.asarray(q[4:4 + self.n], float)
        return [float(q[0]), float(q[1]), float(qd[0]), float(qd[1]), float(eps[0]), float(eps[1])]

    def _measure(self, tick: int, q, qd) -> list[float]:
        p = self.p
        y = self.ideal(q, qd)
        r, rv = p.encoder_resolution, p.velocity_resolution
        if r > 0:
            y[0], y[1] = r * math.floor(y[0] / r + 0.5), r * math.floor(y[1] / r + 0.5)
            y[2], y[3] = rv * math.floor(y[2] / rv + 0.5), rv * math.floor(y[3] / rv + 0.5)
        if p.strain_noise > 0:
            y[4] += p.strain_noise * gaussian(p.noise_seed, 1, tick)
            y[5] += p.strain_noise * gaussian(p.noise_seed, 2, tick)
        return y

    def read(self, t: float, q, qd) -> list[float]:
        """The channels a reading at t reports (the state at t - delay; before the first
        reading that old, the first reading). Reading again at the same t replaces it."""
        tick = int(round(t * 1e6))
        history = self._history
        while history and history[-1][0] >= tick:  # a repeated or rolled-back reading
            history.pop()
        history.append((tick, self._measure(tick, q, qd)))
        due = tick - int(round(self.p.measurement_delay * 1e6))
        while len(history) > 1 and history[1][0] <= due:
            history.popleft()
        return list(history[0][1])

    def get_state(self) -> list:
        return [(tick, list(y)) for tick, y in self._history]

    def set_state(self, state) -> None:
        self._history = deque((int(tick), list(y)) for tick, y in state)
