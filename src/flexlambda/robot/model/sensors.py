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
  between readings. The gauges sit at ``xi_gauge1`` and ``xi_gauge2``
  (sensors.ssv, default 0.497 and 0.289 m: where mode 3 has no curvature,
  docs/model.md §9 says why), not at the plant's ``strain`` output
  (robot.ssv's ``xi_gauge``, the paper's measured strain);
- an optional delay: a reading at t reports what the sensors saw at
  t - ``measurement_delay`` (0 or a multiple of the reading interval).

The noise is a function of (``noise_seed``, channel, the reading time in
whole microseconds) alone, a counter-based generator: a run is reproducible,
a co-simulation and the monolithic reference that read at the same instants
see the same noise, and a rollback through get/set state replays it without
a generator state to save. The delay's history is the model's only state.

The reading is the kernel's (model/kernel/sensors.c, the same for the
native FMUs); the gauge coefficients come from the FE modes here. The plant
FMU and the monolithic reference both read their sensors through
this class (parameters: ssp/sensors.ssv, bound to the plant and to the
controller, whose estimator needs to know its sensors).
"""
from __future__ import annotations

import ctypes
import math
from dataclasses import dataclass
from typing import Mapping

import numpy as np

from ...cosim.errors import UserError
from . import native
from .beam import Strip, StripFE
from .block_structs import SENSOR_HISTORY, SensorSettings, SensorsState, state_view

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
    xi_gauge1: float  # [m] along the long link
    xi_gauge2: float  # [m]

    @classmethod
    def from_mapping(cls, params: Mapping) -> "SensorParameters":
        try:
            p = cls(float(params["encoder_resolution"]), float(params["encoder_velocity_window"]),
                    float(params["strain_noise"]), int(params["noise_seed"]), float(params["measurement_delay"]),
                    float(params["xi_gauge1"]), float(params["xi_gauge2"]))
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

    @property
    def gauge_positions(self) -> tuple[float, float]:
        return self.xi_gauge1, self.xi_gauge2

    def gauges(self, model) -> np.ndarray:
        """The gauges' strain per modal coordinate (2, n) of ``model`` (a RobotModel: its link and its
        n modes): gauge_coefficients at these gauges' positions."""
        return gauge_coefficients(model.params, self.gauge_positions, model.n)

    def reading_variances(self, gauge_noise: float = 0.0) -> np.ndarray:
        """The six channels' noise variances: an encoder's rounding as uniform noise over its
        resolution (r^2 / 12), a gauge's RMS squared, or ``gauge_noise``'s if that is larger."""
        r, rv = self.encoder_resolution, self.velocity_resolution
        gauge = max(self.strain_noise, gauge_noise) ** 2
        return np.array([r * r / 12, r * r / 12, rv * rv / 12, rv * rv / 12, gauge, gauge])


def gauge_coefficients(params: Mapping, positions, n_modes: int | None = None) -> np.ndarray:
    """Strain per unit modal coordinate at the gauges, (len(positions), n): row g is (h/2) φ_i''(ξ_g).

    ``params`` holds the robot's parameters (robot.ssv), ``positions`` the
    gauges' ξ [m] (``SensorParameters.gauge_positions``); the modes are the
    plant's (model/beam.py, tip-normalized).
    """
    n = int(n_modes if n_modes is not None else params["n_modes"])
    strip = Strip.from_parameters(params)
    length = float(params["L1"])
    for xi in positions:
        if not 0.0 < xi < length:
            raise UserError(f"sensors: a gauge at {xi} m is not on the long link (0 < xi < {length} m)")
    fe = StripFE(strip, int(params["n_elements"]))
    _, shapes = fe.modes(n)
    return np.vstack([0.5 * strip.thickness * fe.curvature(shapes, float(xi)) for xi in positions])


def gaussian(seed: int, channel: int, tick: int) -> float:
    """A standard normal number determined by (seed, channel, tick) alone (Box-Muller on two
    splitmix64 hashes; the kernel's lr_gaussian)."""
    return native.load().lr_gaussian(seed & _MASK, channel, tick)


class SensorModel:
    """The six sensor channels of a plant state; see the module docstring.

    Parameters
    ----------
    params : the robot's parameters (robot.ssv) with the sensors' (sensors.ssv)
    n_modes : the plant's number of elastic modes (default ``params['n_modes']``)

    :meth:`read` takes the full coordinates q, q' (nq = 4 + n each) at time t;
    the kernel's sensor block (kernel/sensors.c) computes the reading.
    """

    def __init__(self, params: Mapping, n_modes: int | None = None):
        self.p = p = SensorParameters.from_mapping(params)
        self.gauges = gauge_coefficients(params, p.gauge_positions, n_modes)
        self.n = self.gauges.shape[1]
        lib = native.load()
        self._settings = SensorSettings(p.encoder_resolution, p.encoder_velocity_window, p.strain_noise,
                                        p.noise_seed & _MASK, p.measurement_delay)
        self._buffer = native.block_buffer("sensors_size")
        self._address = native.address(self._buffer)
        err = lib.lr_sensors_init(self._address, ctypes.addressof(self._settings),
                                  native.address(np.ascontiguousarray(self.gauges, float)), self.n)
        if err:
            raise native.KernelError(err, "sensors")
        self._state = state_view(SensorsState, lib.lr_sensors_state_ptr(self._address))
        nq = 4 + self.n
        self._x = np.zeros(2 * nq)
        self._q, self._qd = self._x[:nq], self._x[nq:]
        self._y = np.zeros(6)
        self._read_fn, self._ideal_fn = lib.lr_sensors_read, lib.lr_sensors_ideal
        a = native.address
        self._args = (a(self._q), a(self._qd), a(self._y))

    def ideal(self, q, qd) -> list[float]:
        """The channels of (q, q') without quantization, noise or delay."""
        self._q[:] = q[:len(self._q)]
        self._qd[:] = qd[:len(self._qd)]
        self._ideal_fn(self._address, *self._args)
        return self._y.tolist()

    def read(self, t: float, q, qd) -> list[float]:
        """The channels a reading at t reports (the state at t - delay; before the first
        reading that old, the first reading). Reading again at the same t replaces it."""
        self._q[:] = q
        self._qd[:] = qd
        err = self._read_fn(self._address, t, *self._args)
        if err:
            raise native.KernelError(err, f"sensors at t = {t:.6g} s")
        return self._y.tolist()

    def get_state(self) -> list:
        state = self._state
        return [(int(state.tick[i]), list(state.y[i])) for i in range(state.count)]

    def set_state(self, state) -> None:
        if len(state) > SENSOR_HISTORY:
            raise ValueError(f"sensors: {len(state)} readings in the delay line, the kernel holds {SENSOR_HISTORY}")
        target = self._state
        for i, (tick, y) in enumerate(state):
            target.tick[i] = int(tick)
            target.y[i][:] = [float(v) for v in y]
        target.count = len(state)
