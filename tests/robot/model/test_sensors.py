"""The sensor model (model/sensors.py): what the encoders and the strain gauges report.

- the encoders round to their resolution (position) and to resolution / window
  (velocity);
- the gauges report (h/2) phi''(xi_g) qe, at their own positions: where mode 3
  has no curvature, mode 2 strains them equal and opposite, mode 1 equally;
  a gauge at xi_gauge reads the plant's strain output;
  the noise has the RMS asked for, is reproducible from the seed and differs
  between seeds and channels;
- a delay reports the reading one delay old; a rollback re-reads the same values;
- zero resolution and noise give the exact channels.
"""
import numpy as np
import pytest

from flexlambda.cosim.errors import UserError
from flexlambda.robot.model.plant import Plant, equilibrium_state
from flexlambda.robot.model.robot import RobotModel
from flexlambda.robot.model.sensors import SensorModel, SensorParameters, gaussian, gauge_coefficients
from flexlambda.robot.parameters import load_parameter_set


@pytest.fixture(scope="module")
def params():
    return {**load_parameter_set("robot"), **load_parameter_set("sensors")}


@pytest.fixture(scope="module")
def plant(params):
    model = RobotModel(params)
    return Plant(model, equilibrium_state(model, params["x_ee_start"], params["y_ee_start"]), 5e-4)


def state(rng, qe=1e-3):
    q = np.array([0.0345, -0.59, -2.47, -0.675, 0.0]) + rng.normal(0, 1e-3, 5)
    q[4] = rng.normal(0, qe)
    return q, rng.normal(0, 0.1, 5)


def test_a_gauge_at_xi_gauge_reads_the_plants_strain_output(params, plant):
    plant.advance(0.05, (20.0, -10.0))  # bend the strip
    coefficients = gauge_coefficients(params, (params["xi_gauge"], params["xi_gauge2"]))
    assert coefficients.shape == (2, 1)
    assert coefficients[0] @ plant.q[4:] == pytest.approx(plant.strain, rel=1e-12)


def test_the_gauges_sit_where_mode_three_has_no_curvature(params):
    """Blind to mode 3, mode 2 equal and opposite, mode 1 equal (docs/model.md §9)."""
    positions = SensorParameters.from_mapping(params).gauge_positions
    c = gauge_coefficients(params, positions, n_modes=3)
    assert positions[1] < params["xi_mid"] < positions[0]
    assert np.all(np.abs(c[:, 2]) < 0.05 * c[:, 0])  # mode 3 strains them by less than 5 % of mode 1
    assert c[0, 0] == pytest.approx(c[1, 0], rel=0.01) and c[0, 0] > 0
    assert c[0, 1] == pytest.approx(-c[1, 1], rel=0.01)
    # off the nodes the third mode strains the strip 30 times more than the first does
    ref = gauge_coefficients(params, (params["xi_gauge"],), n_modes=3)
    assert abs(ref[0, 2]) > 20 * ref[0, 0]


def test_encoders_round_to_their_resolution(params):
    sensors = SensorModel({**params, "strain_noise": 0.0})
    rng = np.random.default_rng(3)
    for k in range(50):
        q, qd = state(rng)
        y = sensors.read(k * 1e-3, q, qd)
        r, rv = params["encoder_resolution"], params["encoder_resolution"] / params["encoder_velocity_window"]
        for value, exact, step in ((y[0], q[0], r), (y[1], q[1], r), (y[2], qd[0], rv), (y[3], qd[1], rv)):
            assert abs(value - exact) <= step / 2 * (1 + 1e-9)
            assert value / step == pytest.approx(round(value / step), abs=1e-6)


def test_gauge_noise_has_its_rms_and_is_reproducible(params):
    q, qd = np.array([0.0345, -0.59, -2.47, -0.675, 1e-3]), np.zeros(5)
    exact = SensorModel({**params, "strain_noise": 0.0}).read(0.0, q, qd)[4:]

    def noise(seed):
        sensors = SensorModel({**params, "noise_seed": seed})
        return np.array([np.subtract(sensors.read(k * 1e-3, q, qd)[4:], exact) for k in range(4000)])

    a, b = noise(1), noise(2)
    assert np.std(a, axis=0) == pytest.approx([5e-7, 5e-7], rel=0.05)
    assert abs(np.mean(a)) < 3 * 5e-7 / np.sqrt(a.size)
    assert abs(np.corrcoef(a[:, 0], a[:, 1])[0, 1]) < 0.06  # the two gauges independent
    assert abs(np.corrcoef(a[:-1, 0], a[1:, 0])[0, 1]) < 0.06  # white between readings
    assert np.array_equal(a, noise(1))
    assert not np.allclose(a, b)
    assert gaussian(7, 1, 123) == gaussian(7, 1, 123) != gaussian(7, 2, 123)


def test_a_delay_reports_the_reading_one_delay_old(params):
    now = SensorModel(params)
    late = SensorModel({**params, "measurement_delay": 2e-3})
    rng = np.random.default_rng(5)
    readings = []
    for k in range(10):
        q, qd = state(rng)
        readings.append(now.read(k * 1e-3, q, qd))
        got = late.read(k * 1e-3, q, qd)
        assert got == readings[max(k - 2, 0)]


def test_a_rollback_reads_the_same_again(params):
    sensors = SensorModel({**params, "measurement_delay": 1e-3})
    rng = np.random.default_rng(9)
    states = [state(rng) for _ in range(6)]
    for k in range(3):
        sensors.read(k * 1e-3, *states[k])
    saved = sensors.get_state()
    first = [sensors.read(k * 1e-3, *states[k]) for k in range(3, 6)]
    sensors.set_state(saved)
    assert [sensors.read(k * 1e-3, *states[k]) for k in range(3, 6)] == first


def test_ideal_channels(params):
    sensors = SensorModel({**params, "encoder_resolution": 0.0, "strain_noise": 0.0})
    q, qd = state(np.random.default_rng(1))
    assert sensors.read(0.0, q, qd) == sensors.ideal(q, qd)


@pytest.mark.parametrize("bad", [{"encoder_resolution": -1e-6}, {"strain_noise": float("nan")},
                                 {"encoder_velocity_window": 0.0}, {"xi_gauge2": 0.9}])
def test_bad_parameters_are_one_line_errors(params, bad):
    with pytest.raises(UserError):
        SensorModel({**params, **bad})


_MASK = (1 << 64) - 1


def _mix(x: int) -> int:
    """splitmix64's finalizer, in Python integers."""
    x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9 & _MASK
    x = (x ^ (x >> 27)) * 0x94D049BB133111EB & _MASK
    return x ^ (x >> 31)


def python_gaussian(seed: int, channel: int, tick: int) -> float:
    """The counter-based noise as stated: Box-Muller on two splitmix64 hashes of (seed, channel, tick)."""
    import math

    base = _mix((seed & _MASK) ^ 0x9E3779B97F4A7C15)
    key = _mix(base ^ (((tick & 0xFFFFFFFFFFFF) << 8) | (channel & 0xFF)))
    u1 = ((key >> 11) + 1) * 2.0 ** -53
    u2 = (_mix(key ^ 0xD1B54A32D192ED03) >> 11) * 2.0 ** -53
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)


@pytest.mark.parametrize("seed", [0, 7, -3, 2**63 + 5])
def test_the_kernels_noise_is_its_python_statement(seed):
    rng = np.random.default_rng(5)
    for tick in [0, 1, 999, 10**6, *rng.integers(0, 2**40, 40).tolist()]:
        for channel in (1, 2):
            assert gaussian(seed, channel, tick) == python_gaussian(seed, channel, tick)


def test_the_kernels_channels_are_the_numpy_statement(params):
    """Quantization and noise on top of y = [s, s', gauges @ qe], to the bit."""
    import math

    sensors = SensorModel(params)
    p = sensors.p
    rng = np.random.default_rng(9)
    for k in range(50):
        q, qd = state(rng)
        t = k * 1e-3
        y = [q[0], q[1], qd[0], qd[1], *(sensors.gauges @ q[4:4 + sensors.n])]
        r, rv = p.encoder_resolution, p.velocity_resolution
        y[:2] = [r * math.floor(v / r + 0.5) for v in y[:2]]
        y[2:4] = [rv * math.floor(v / rv + 0.5) for v in y[2:4]]
        tick = int(round(t * 1e6))
        y[4] += p.strain_noise * python_gaussian(p.noise_seed, 1, tick)
        y[5] += p.strain_noise * python_gaussian(p.noise_seed, 2, tick)
        assert sensors.read(t, q, qd) == y
