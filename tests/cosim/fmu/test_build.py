"""The builder: units, dependencies and capabilities in modelDescription.xml, fmpy's verdict."""
import zipfile

import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from flexlambda.cosim.errors import UserError
from flexlambda.cosim.fmu.builder import build_fmu
from fmu_helpers import SLAVES, run_isolated


def test_fmpy_finds_no_problems(integrator_fmu):
    assert validate_fmu(str(integrator_fmu)) == []


def test_every_real_has_a_defined_unit(integrator_fmu):
    md = read_model_description(str(integrator_fmu))
    units = {unit.name: unit for unit in md.unitDefinitions}
    reals = {v.name: v.unit for v in md.modelVariables if v.type == "Real"}
    assert reals == {"u": "N", "gain": "1", "y": "N.s", "yu": "N"}
    assert (units["N"].baseUnit.kg, units["N"].baseUnit.m, units["N"].baseUnit.s) == (1, 1, -2)
    assert (units["N.s"].baseUnit.kg, units["N.s"].baseUnit.m, units["N.s"].baseUnit.s) == (1, 1, -1)


def test_output_dependencies_are_the_declared_ones(integrator_fmu):
    md = read_model_description(str(integrator_fmu))
    outputs = {u.variable.name: [d.name for d in u.dependencies] for u in md.outputs}
    assert outputs == {"y": [], "yu": ["u"], "mode": []}
    initial = {u.variable.name: sorted(d.name for d in u.dependencies) for u in md.initialUnknowns}
    # at initialization, the parameters are knowns too
    assert initial == {"y": ["gain"], "yu": ["gain", "u"], "mode": ["gain"]}
    xml = zipfile.ZipFile(integrator_fmu).read("modelDescription.xml").decode()
    assert 'dependencies="1"' in xml and 'unit="N.s"' in xml


def test_capabilities_and_string_variability(integrator_fmu):
    md = read_model_description(str(integrator_fmu))
    cs = md.coSimulation
    assert cs.canGetAndSetFMUstate and cs.canSerializeFMUstate and cs.canHandleVariableCommunicationStepSize
    mode = next(v for v in md.modelVariables if v.name == "mode")
    assert mode.variability == "discrete"


def test_runs_in_a_python_without_flexlambda(integrator_fmu):
    result = run_isolated("""
        import fmpy
        res = fmpy.simulate_fmu(sys.argv[1], stop_time=1.0, output_interval=0.1,
                                start_values={"u": 1.0}, output=["y", "yu"])
        print(repr(float(res["y"][-1])), repr(float(res["yu"][-1])))
        """, str(integrator_fmu))
    assert result.returncode == 0, result.stderr
    y, yu = map(float, result.stdout.split())
    # the same recurrence as Integrator.do_step, 10 steps of 0.1 with u = 1, gain = 2
    memory, expected = [0.0, 0.0, 0.0], 0.0
    for step in range(1, 11):
        memory = [1.0] + memory[:2]
        expected += 0.1 * 2.0 * sum(memory) / 3 + 1e-3 * step
    assert y == pytest.approx(expected, rel=1e-12)
    assert yu == 2.0


def _write(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    return path


SLAVE_HEAD = """
from pythonfmu import Fmi2Causality, Real
from flexlambda.cosim.fmu.slave import StatefulSlave
"""


@pytest.mark.parametrize("body, reason", [
    ("class Bad(StatefulSlave):\n    units = {}\n    def __init__(self, **kw):\n        super().__init__(**kw)\n"
     "        self.y = 0.0\n        self.register_variable(Real('y', causality=Fmi2Causality.output))\n"
     "    def do_step(self, t, h):\n        return True\n", "no unit declared for the Real variable(s) y"),
    ("class Bad(StatefulSlave):\n    units = {'y': 'furlong'}\n    def __init__(self, **kw):\n"
     "        super().__init__(**kw)\n        self.y = 0.0\n"
     "        self.register_variable(Real('y', causality=Fmi2Causality.output))\n"
     "    def do_step(self, t, h):\n        return True\n", "unknown unit 'furlong'"),
    ("class Bad(StatefulSlave):\n    units = {'y': 'm'}\n    output_dependencies = {'y': ['nothing']}\n"
     "    def __init__(self, **kw):\n        super().__init__(**kw)\n        self.y = 0.0\n"
     "        self.register_variable(Real('y', causality=Fmi2Causality.output))\n"
     "    def do_step(self, t, h):\n        return True\n", "names 'nothing', which is not a variable"),
    ("class Bad(StatefulSlave):\n    def __init__(self, **kw):\n        raise RuntimeError('no robot')\n"
     "    def do_step(self, t, h):\n        return True\n", "RuntimeError: no robot"),
    ("class Bad(StatefulSlave)\n    pass\n", "syntax error"),
    ("import flexlambda.cosim.fmu.slave\n", "bare import"),
])
def test_bad_sources_give_one_line_reasons(tmp_path, body, reason):
    source = _write(tmp_path, "Bad.py", SLAVE_HEAD + body)
    with pytest.raises(UserError) as info:
        build_fmu(source, tmp_path / "out")
    message = str(info.value)
    assert reason in message and "\n" not in message


def test_missing_source_is_a_user_error(tmp_path):
    with pytest.raises(UserError, match="no such Python source"):
        build_fmu(tmp_path / "Nope.py", tmp_path)


def test_build_leaves_the_interpreter_clean(tmp_path):
    import sys

    before_modules, before_path = set(sys.modules), list(sys.path)
    build_fmu(SLAVES / "Integrator.py", tmp_path)
    assert not [m for m in set(sys.modules) - before_modules if m.startswith(("_flexlambda_", "Integrator"))]
    assert sys.path == before_path


def test_the_fmu_offers_only_the_platform_its_compiled_resources_run_on(integrator_fmu):
    """The bundled package carries compiled kernels for the build platform: no other binaries."""
    from fmpy import platform

    names = zipfile.ZipFile(integrator_fmu).namelist()
    assert any(n.startswith("resources/") and n.endswith(".so") for n in names)
    platforms = {n.split("/")[1] for n in names if n.startswith("binaries/")}
    assert platforms == {platform}
    assert read_model_description(str(integrator_fmu)) is not None
