"""A WarmSystem reruns one loaded system: every run identical, to the bit, to a fresh cosimulate of its options.

The system: two C masses on a C spring, and the Python Integrator FMU (pythonfmu, a
hidden history-dependent state) integrating the spring force, so both kinds of FMU
are reset between runs (fmi2Reset) and parameterized anew.
"""
import json

import numpy as np
import pytest

from flexlambda.cosim.master import warm
from flexlambda.cosim.master.run import cosimulate
from flexlambda.cosim.master.system import CosimulationError
from flexlambda.cosim.master.warm import WarmSystem, warm_system

from cosim_ssd import MASS, SPRING, write_ssd

INTEGRATOR = [("u", "input", "N"), ("y", "output", "N.s")]
POINTS = [  # --param texts of successive runs: each changes what the last one set, or nothing
    [],
    ["spring.k=9.0", "integrator.gain=0.5"],
    ["mass1.x0=0.25"],
    [],
]
METRIC_FREE = ("wall_time_s", "loop_wall_time_s", "real_time_factor", "timing")


@pytest.fixture
def system(tmp_path, c_fmu, integrator_fmu):
    mass = c_fmu("FaultyMass")  # the Mass of Mass/, with a fault on command (--param mass1.fault=1)
    return write_ssd(tmp_path / "sys", {
        "mass1": (mass, MASS, {"x0": 1.0}),
        "mass2": (mass, MASS, {}),
        "spring": (c_fmu("SpringDamper"), SPRING, {"k": 4.0, "d": 0.1}),
        "integrator": (integrator_fmu, INTEGRATOR, {}),
    }, [("mass1.x", "spring.x1"), ("mass1.v", "spring.v1"), ("mass2.x", "spring.x2"), ("mass2.v", "spring.v2"),
        ("spring.F1", "mass1.F"), ("spring.F2", "mass2.F"), ("spring.F1", "integrator.u")], stop=0.1)


def same_run(first_dir, second_dir) -> None:
    """result.csv byte for byte, and the summary but for where and how fast it ran."""
    assert (first_dir / "result.csv").read_bytes() == (second_dir / "result.csv").read_bytes()
    first, second = (json.loads((d / "summary.json").read_text()) for d in (first_dir, second_dir))
    for key in METRIC_FREE:
        first.pop(key, None), second.pop(key, None)
    assert json.dumps(first, sort_keys=True) == json.dumps(second, sort_keys=True)


def test_every_warm_run_equals_a_fresh_run_of_the_same_options(system, tmp_path):
    with WarmSystem(system) as warm_one:
        for i, params in enumerate(POINTS):
            options = dict(step=1e-3, params=params, algorithm="gauss-seidel")
            warm_result = warm_one.cosimulate(system, out=tmp_path / f"warm{i}", **options)
            fresh_result = cosimulate(system, out=tmp_path / f"fresh{i}", **options)
            same_run(tmp_path / f"warm{i}", tmp_path / f"fresh{i}")
            assert np.array_equal(warm_result.data, fresh_result.data)
        fmus = list(warm_one._fmus.values())
        assert len(fmus) == 4 and all(fmu.live for fmu in fmus)  # one instance per component, kept
        assert warm_one.runs == len(POINTS)
    assert not any(fmu.live for fmu in fmus)  # closing frees them


def test_a_failed_run_frees_the_fmus_and_the_next_run_is_a_fresh_one(system, tmp_path):
    with WarmSystem(system) as warm_one:
        warm_one.cosimulate(step=1e-3, stop=0.05)
        with pytest.raises(CosimulationError, match="fault_at reached"):
            warm_one.cosimulate(step=1e-3, params=["mass1.fault=1", "mass1.fault_at=0.05"])
        assert not any(fmu.live for fmu in warm_one._fmus.values())
        warm_one.cosimulate(system, step=1e-3, params=["integrator.gain=3.0"], out=tmp_path / "after")
    cosimulate(system, step=1e-3, params=["integrator.gain=3.0"], out=tmp_path / "fresh")
    same_run(tmp_path / "after", tmp_path / "fresh")


def test_bad_input_leaves_the_warm_system_usable(system, tmp_path):
    with WarmSystem(system) as warm_one:
        warm_one.cosimulate(step=1e-3, stop=0.05)
        with pytest.raises(Exception, match="no variable 'nope'"):
            warm_one.cosimulate(step=1e-3, params=["spring.nope=1"])
        warm_one.cosimulate(system, step=1e-3, out=tmp_path / "warm")
    cosimulate(system, step=1e-3, out=tmp_path / "fresh")
    same_run(tmp_path / "warm", tmp_path / "fresh")


def test_one_warm_system_per_file_in_a_process(system, monkeypatch):
    monkeypatch.setattr(warm, "_SYSTEMS", {})
    first = warm_system(system)
    try:
        assert warm_system(str(system)) is first
    finally:
        warm.close_warm_systems()
    assert warm_system(system) is not first
    warm.close_warm_systems()
