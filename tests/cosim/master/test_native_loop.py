"""The compiled step loop (cosim/native_loop) gives what the Python loop gives, bit for bit."""
from types import SimpleNamespace

import numpy as np
import pytest

from flexlambda.cosim.master import native_loop
from flexlambda.cosim.master.algorithms import _native_possible
from flexlambda.cosim.master.run import cosimulate
from flexlambda.cosim.master.system import CosimulationError

from cosim_ssd import two_masses, write_ssd
from test_fmi3 import fmi3_fmu, mass_spring_mass  # noqa: F401  (the fixture)

pytestmark = pytest.mark.skipif(native_loop.load() is None, reason="the compiled step loop is not built")


def both_loops(monkeypatch, ssd, **kwargs):
    """(Python loop's result, compiled loop's result) of the same run; a failure's (message, partial result)."""
    results = []
    for flag in ("0", "1"):
        monkeypatch.setenv("FLEXLAMBDA_NATIVE_LOOP", flag)
        try:
            results.append(cosimulate(ssd, **kwargs))
        except CosimulationError as exc:
            results.append((str(exc), exc.partial))
    return results


def assert_same_run(python, native):
    assert python.summary["loop"] == "python" and native.summary["loop"] == "native"
    assert python.names == native.names
    assert np.array_equal(python.data, native.data)  # no tolerance: the same arithmetic
    assert python.summary["steps"] == native.summary["steps"]
    for name, timing in python.summary["timing"].items():
        assert native.summary["timing"][name]["calls"] == timing["calls"] > 0
    # The compiled loop times its calls with a counter that it converts to seconds by the run's
    # wall time: every time is positive and together they fit in the loop.
    timings = native.summary["timing"].values()
    assert all(t["doStep_s"] > 0 and t["get_s"] >= 0 and t["set_s"] >= 0 for t in timings)
    assert sum(t["doStep_s"] + t["get_s"] + t["set_s"] for t in timings) <= native.summary["loop_wall_time_s"]


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_two_masses(tmp_path, c_fmu, monkeypatch, algorithm):
    ssd = two_masses(tmp_path / "sys", c_fmu, d=0.3)
    assert_same_run(*both_loops(monkeypatch, ssd, step=1e-3, stop=2.5, algorithm=algorithm))


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_multirate(tmp_path, c_fmu, monkeypatch, algorithm):
    ssd = two_masses(tmp_path / "sys", c_fmu)
    python, native = both_loops(monkeypatch, ssd, step=2.5e-4, stop=0.5, algorithm=algorithm,
                                multiples=["mass2=4", "spring=2"])
    assert_same_run(python, native)
    assert native.summary["timing"]["mass2"]["calls"] == 500


def test_unit_conversion_and_transformation(tmp_path, c_fmu, monkeypatch):
    gain = c_fmu("Gain")
    units = ('<ssc:Unit name="mm"><ssc:BaseUnit m="1" factor="0.001"/></ssc:Unit>'
             '<ssc:Unit name="m"><ssc:BaseUnit m="1"/></ssc:Unit>')
    io = [("u", "input", "m"), ("y", "output", None)]
    ssd = write_ssd(tmp_path / "sys", {
        "source": (gain, [("u", "input", None), ("y", "output", "mm")], {"b": 250.0, "k": 0.5}),
        "meters": (gain, io, {"k": 1.5}),
        "scaled": (gain, io, {}),
    }, [("source.y", "meters.u"), ("source.y", "scaled.u", 3.0, 1.0)], units=units)
    python, native = both_loops(monkeypatch, ssd, step=0.1, stop=0.3, record=["source.y", "meters.y", "scaled.y"])
    assert_same_run(python, native)
    assert native.column("meters.y") == pytest.approx([1.5 * 0.25] * 4)
    assert native.column("scaled.y") == pytest.approx([3 * 0.25 + 1] * 4)


def test_fmi3_and_fmi2_mixed(tmp_path, fmi3_fmu, c_fmu, monkeypatch):  # noqa: F811
    ssd = mass_spring_mass(tmp_path / "mixed", fmi3_fmu("Mass"), c_fmu("SpringDamper"), d=0.2)
    for algorithm in ("gauss-seidel", "jacobi"):
        assert_same_run(*both_loops(monkeypatch, ssd, step=1e-3, stop=1.0, algorithm=algorithm))


def test_a_failure_mid_run_reads_the_same(tmp_path, c_fmu, monkeypatch):
    ssd = two_masses(tmp_path / "sys", c_fmu)
    (python_message, python), (native_message, native) = both_loops(
        monkeypatch, ssd, step=0.01, stop=1.0, params=["mass2.fail_at=0.5"])
    assert native_message == python_message and "mass2" in native_message and "doStep" in native_message
    assert np.array_equal(python.data, native.data) and len(native.data) == 51
    assert native.summary["steps"] == python.summary["steps"] == 50


def test_an_fmi3_request_to_terminate_reads_the_same(tmp_path, fmi3_fmu, c_fmu, monkeypatch):  # noqa: F811
    ssd = mass_spring_mass(tmp_path / "mixed", fmi3_fmu("Mass"), c_fmu("SpringDamper"))
    (python_message, python), (native_message, native) = both_loops(
        monkeypatch, ssd, step=0.01, stop=1.0, algorithm="jacobi", params=["mass1.terminate_at=0.25"])
    assert native_message == python_message and "asked to terminate" in native_message
    assert np.array_equal(python.data, native.data) and len(native.data) == 25


def test_chunks_join_without_a_seam(tmp_path, c_fmu, monkeypatch):
    ssd = two_masses(tmp_path / "sys", c_fmu, d=0.3)
    whole = cosimulate(ssd, step=1e-3, stop=1.0)
    monkeypatch.setattr(native_loop, "CHUNK", 7)  # 1000 steps in 143 calls, the last one short
    chunked = cosimulate(ssd, step=1e-3, stop=1.0)
    assert chunked.summary["loop"] == "native" and np.array_equal(whole.data, chunked.data)


def test_the_python_loop_runs_what_the_compiled_one_cannot():
    class Plain:  # a component without C entry points (a remote one, say)
        def native_calls(self):
            return None

    class WithCalls:
        def native_calls(self):
            return object()

    plan_of = lambda *components: [SimpleNamespace(name=f"c{i}", component=c)  # noqa: E731
                                   for i, c in enumerate(components)]
    assert _native_possible(plan_of(WithCalls(), WithCalls()), observer=None)
    assert not _native_possible(plan_of(WithCalls(), Plain()), observer=None)
    assert not _native_possible(plan_of(WithCalls()), observer=object())  # it cannot record for any observer
