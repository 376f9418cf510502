"""The EE force of eq. (19)-(20) and its step average."""
import math
from pathlib import Path

import fmpy
import pytest
from lxml import etree
from scipy.integrate import quad

from flexlambda.cosim.errors import UserError
from flexlambda.robot.model.loads import EEForceParameters, ee_force, ee_force_average
from flexlambda.cosim.ssp.reader import read_parameter_set

SSP = Path(__file__).resolve().parents[3] / "ssp"


@pytest.fixture(scope="module")
def p() -> EEForceParameters:
    return EEForceParameters.from_mapping(read_parameter_set(SSP / "load.ssv"))


def test_defaults_load_from_the_parameter_file(p):
    assert (p.A_sin, p.omega, p.A_step, p.t_on, p.t_off, p.t_m, p.dir_x, p.dir_y, p.enabled) == \
        (0.1, 40.0, 1.0, 0.1, 0.4, 0.2, 1.0, -1.0, True)


def test_missing_parameters_are_named():
    with pytest.raises(UserError, match="omega"):
        EEForceParameters.from_mapping({"A_sin": 0.1})


def _paper(tau):
    """Eq. (19)-(20) written out with the paper's numbers, tau from the motion start."""
    if tau < 0:
        return 0.0, 0.0
    f = 0.1 * math.sin(40 * tau) + (1.0 if 0.1 <= tau <= 0.4 else 0.0)
    return f, -f


@pytest.mark.parametrize("tau", [-0.2, -1e-9, 0.0, 0.05, 0.1 - 1e-12, 0.1, 0.25, 0.4, 0.4 + 1e-12, 0.55, 0.7])
def test_matches_eq_19_20_on_the_motion_time_axis(p, tau):
    assert ee_force(p.t_m + tau, p) == pytest.approx(_paper(tau), abs=1e-15)


def test_the_step_window_includes_its_edges(p):
    before, at_on = ee_force(p.t_m + 0.1 - 1e-9, p)[0], ee_force(p.t_m + 0.1, p)[0]
    assert at_on - before == pytest.approx(1.0, abs=1e-6)
    assert ee_force(p.t_m + 0.4, p)[0] - ee_force(p.t_m + 0.4 + 1e-9, p)[0] == pytest.approx(1.0, abs=1e-6)


def test_disabled_gives_zero(p):
    off = EEForceParameters(**{**p.__dict__, "enabled": False})
    assert ee_force(p.t_m + 0.2, off) == (0.0, 0.0)
    assert ee_force_average(p.t_m + 0.2, 1e-3, off) == (0.0, 0.0)


@pytest.mark.parametrize("t, h", [(0.0, 0.1), (0.15, 0.1), (0.2995, 1e-3), (0.3, 1e-3), (0.4, 0.25),
                                  (0.5, 1e-4), (0.5995, 1e-3), (0.1, 1.0), (0.33, 1e-7)])
def test_step_average_equals_quadrature(p, t, h):
    breaks = [b for b in (p.t_m, p.t_m + p.t_on, p.t_m + p.t_off) if t < b < t + h]
    mean, _ = quad(lambda s: ee_force(s, p)[0], t, t + h, points=breaks or None, epsabs=1e-14, epsrel=1e-12,
                   limit=200)
    fx, fy = ee_force_average(t, h, p)
    assert fx == pytest.approx(mean / h, rel=1e-9, abs=1e-12)
    assert fy == -fx


def test_zero_step_average_is_the_value(p):
    assert ee_force_average(0.45, 0.0, p) == ee_force(0.45, p)


def test_parameter_file_is_valid_ssp():
    schema = etree.XMLSchema(etree.parse(str(Path(fmpy.__file__).parent / "ssp" / "schema"
                                             / "SystemStructureParameterValues.xsd")))
    document = etree.parse(str(SSP / "load.ssv"))
    assert schema.validate(document), schema.error_log
