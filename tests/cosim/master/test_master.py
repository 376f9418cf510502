"""The co-simulation master on FMUs that are not ours: C source FMUs wired by hand-written SSDs."""
import json

import numpy as np
import pytest

from flexlambda.cosim.command_line import main
from flexlambda.cosim.master.run import cosimulate
from flexlambda.cosim.errors import UserError

from cosim_ssd import two_masses, write_ssd

GAIN = [("u", "input", None), ("y", "output", None)]


def analytic_x1(t, k=4.0, x1=1.0):
    """Two unit masses joined by a spring (no damping), mass1 displaced by x1 from rest."""
    omega = np.sqrt(2 * k)
    return 0.5 * x1 * (1 + np.cos(omega * t))


def against_the_analytic_solution(ssd) -> dict:
    """Each algorithm's 2 s run of two unit masses on a spring (mass1 at x1=1) and its largest
    deviation from ``analytic_x1``; checks the time grid and the momentum on the way."""
    runs = {}
    for algorithm in ("jacobi", "gauss-seidel", "iterative"):
        result = cosimulate(ssd, step=2.5e-4, stop=2.0, algorithm=algorithm)
        t = result.column("time")
        assert t[0] == 0 and t[-1] == pytest.approx(2.0) and len(t) == 8001
        # momentum is conserved by the exact spring force exchange
        assert np.allclose(result.column("mass1.v") + result.column("mass2.v"), 0, atol=1e-9)
        runs[algorithm] = (result, np.max(np.abs(result.column("mass1.x") - analytic_x1(t))))
    errors = {algorithm: error for algorithm, (_, error) in runs.items()}
    assert max(errors.values()) < 2e-3, errors
    assert errors["gauss-seidel"] < errors["jacobi"]
    return runs


def test_two_masses_match_the_analytic_solution(tmp_path, c_fmu):
    against_the_analytic_solution(two_masses(tmp_path / "sys", c_fmu))


def observed_order(steps: list[float], errors: list[float]) -> float:
    """The slope of log(error) over log(step): the convergence order a set of runs shows."""
    slope, _ = np.polyfit(np.log(steps), np.log(errors), 1)
    return float(slope)


@pytest.mark.slow
def test_convergence_order_over_steps(tmp_path, c_fmu):
    ssd = two_masses(tmp_path / "sys", c_fmu, d=0.5)
    reference = cosimulate(ssd, step=1e-5, stop=1.0, algorithm="gauss-seidel").column("mass1.x")[-1]
    steps = [4e-3, 2e-3, 1e-3, 5e-4]
    orders = {}
    for algorithm in ("jacobi", "gauss-seidel", "iterative"):
        errors = [abs(cosimulate(ssd, step=h, stop=1.0, algorithm=algorithm).column("mass1.x")[-1] - reference)
                  for h in steps]
        orders[algorithm] = observed_order(steps, errors)
    # zero-order hold on the coupling makes all three first order
    for algorithm, order in orders.items():
        assert 0.85 < order < 1.15, orders


def test_unit_conversion_and_linear_transformation(tmp_path, c_fmu):
    gain = c_fmu("Gain")
    units = ('<ssc:Unit name="mm"><ssc:BaseUnit m="1" factor="0.001"/></ssc:Unit>'
             '<ssc:Unit name="m"><ssc:BaseUnit m="1"/></ssc:Unit>')
    ssd = write_ssd(tmp_path / "sys", {
        "source": (gain, [("u", "input", None), ("y", "output", "mm")], {"b": 250.0}),
        "meters": (gain, [("u", "input", "m"), ("y", "output", None)], {}),
        "scaled": (gain, [("u", "input", "m"), ("y", "output", None)], {}),
    }, [("source.y", "meters.u"), ("source.y", "scaled.u", 3.0, 1.0)], units=units)
    result = cosimulate(ssd, step=0.1, stop=0.3, record=["source.y", "meters.y", "scaled.y"])
    assert result.column("source.y") == pytest.approx([250.0] * 4)
    assert result.column("meters.y") == pytest.approx([0.25] * 4)
    assert result.column("scaled.y") == pytest.approx([3 * 0.25 + 1] * 4)


def test_incompatible_units_are_refused(tmp_path, c_fmu):
    gain = c_fmu("Gain")
    units = '<ssc:Unit name="s"><ssc:BaseUnit s="1"/></ssc:Unit><ssc:Unit name="m"><ssc:BaseUnit m="1"/></ssc:Unit>'
    ssd = write_ssd(tmp_path / "sys", {"a": (gain, [("y", "output", "s")], {}),
                                       "b": (gain, [("u", "input", "m")], {})},
                    [("a.y", "b.u")], units=units)
    with pytest.raises(UserError, match="different dimensions"):
        cosimulate(ssd, step=0.1, stop=0.1)


def test_multirate(tmp_path, c_fmu):
    ssd = two_masses(tmp_path / "sys", c_fmu)
    result = cosimulate(ssd, step=2.5e-4, stop=1.0, algorithm="gauss-seidel", multiples=["mass2=4"])
    timing = result.summary["timing"]
    assert timing["mass2"]["calls"] == timing["mass1"]["calls"] // 4 == 1000
    # mass2's outputs change only at the end of each of its 4-step windows
    x2 = result.column("mass2.x")
    changes = np.flatnonzero(np.diff(x2)) + 1
    assert np.all(changes % 4 == 0)
    t = result.column("time")
    assert np.max(np.abs(result.column("mass1.x") - analytic_x1(t))) < 0.02
    with pytest.raises(UserError, match="does not fit"):
        cosimulate(ssd, step=2.5e-4, stop=1.0, multiples=["mass2=3"])


def loop_system(tmp_path, gain, k1, k2, b1):
    return write_ssd(tmp_path / "sys", {"g1": (gain, GAIN, {"k": k1, "b": b1}),
                                        "g2": (gain, GAIN, {"k": k2})},
                     [("g1.y", "g2.u"), ("g2.y", "g1.u")])


def test_algebraic_loop_is_settled_at_initialization(tmp_path, c_fmu):
    ssd = loop_system(tmp_path, c_fmu("Gain"), 0.5, 0.5, 1.0)
    result = cosimulate(ssd, step=0.1, stop=0.2)
    # y1 = k1 * k2 * y1 + b1
    assert result.column("g1.y")[0] == pytest.approx(1 / (1 - 0.25), rel=1e-9)
    assert result.summary["init_iterations"] > 2


def test_algebraic_loop_that_diverges_is_a_clear_error(tmp_path, c_fmu, capsys):
    ssd = loop_system(tmp_path, c_fmu("Gain"), 1.0, 1.0, 1.0)
    status = main(["run", "--ssp", str(ssd), "--step", "0.1", "--stop", "0.2", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip()
    assert status != 0 and "\n" not in err and "algebraic loop did not settle" in err


def test_iterative_refused_for_a_component_without_rollback(tmp_path, c_fmu):
    ssd = loop_system(tmp_path, c_fmu("Gain"), 0.5, 0.5, 1.0)
    with pytest.raises(UserError, match=r"iterative coupling needs to roll back.*'g1', 'g2'.*canGetAndSetFMUstate"):
        cosimulate(ssd, step=0.1, stop=0.2, algorithm="iterative")


def test_replacement_that_lacks_an_input_is_refused(tmp_path, c_fmu, capsys):
    ssd = two_masses(tmp_path / "sys", c_fmu)
    status = main(["run", "--ssp", str(ssd), "--stop", "0.01", "--replace", f"spring={c_fmu('Gain')}",
                   "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip()
    assert status != 0 and "\n" not in err
    for problem in ("no input 'x1'", "no input 'v2'", "no output 'F1'"):
        assert problem in err
    assert not (tmp_path / "o" / "result.csv").exists()


def test_compatible_replacement_runs(tmp_path, c_fmu):
    ssd = two_masses(tmp_path / "sys", c_fmu)
    copy = tmp_path / "other_spring.fmu"
    copy.write_bytes(c_fmu("SpringDamper").read_bytes())
    original = cosimulate(ssd, step=1e-3, stop=0.1)
    replaced = cosimulate(ssd, step=1e-3, stop=0.1, replace={"spring": str(copy)})
    assert np.array_equal(original.data, replaced.data)


def test_error_mid_run_keeps_the_rows_so_far(tmp_path, c_fmu, capsys):
    ssd = two_masses(tmp_path / "sys", c_fmu)
    out = tmp_path / "o"
    status = main(["run", "--ssp", str(ssd), "--step", "0.01", "--stop", "1", "--param", "mass2.fail_at=0.5",
                   "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert status != 0 and "\n" not in err
    assert "mass2" in err and "doStep" in err and "fail_at reached" in err
    data = np.loadtxt(out / "result.csv", delimiter=",", skiprows=1)
    assert data[-1, 0] == pytest.approx(0.5) and len(data) == 51
    summary = json.loads((out / "summary.json").read_text())
    assert summary["steps"] == 50 and "fail_at reached" in summary["error"]


def test_unknown_connector_is_a_one_line_error(tmp_path, c_fmu, capsys):
    ssd = two_masses(tmp_path / "sys", c_fmu)
    ssd.write_text(ssd.read_text().replace('startConnector="F1"', 'startConnector="F9"'))
    status = main(["run", "--ssp", str(ssd), "--stop", "0.01"])
    err = capsys.readouterr().err.strip()
    assert status == 2 and "\n" not in err and "no connector 'F9'" in err


def test_ssd_connector_that_the_fmu_lacks(tmp_path, c_fmu):
    ssd = write_ssd(tmp_path / "sys", {"g": (c_fmu("Gain"), [("u", "input", None), ("z", "output", None)], {})}, [])
    with pytest.raises(UserError, match="component 'g'.*no output 'z'"):
        cosimulate(ssd, step=0.1, stop=0.1)


def test_step_the_fmu_cannot_take_is_refused(tmp_path, c_fmu):
    fixed = c_fmu("Mass", patch={'canHandleVariableCommunicationStepSize="true"':
                                 'canHandleVariableCommunicationStepSize="false"',
                                 "<ModelVariables>": '<DefaultExperiment stepSize="0.002"/><ModelVariables>'})
    ssd = two_masses(tmp_path / "sys", c_fmu, mass_fmu=fixed)
    with pytest.raises(UserError, match="whole multiples of its step 0.002"):
        cosimulate(ssd, step=1e-3, stop=0.1)
    assert cosimulate(ssd, step=4e-3, stop=0.1).summary["steps"] == 25
    with pytest.raises(UserError, match="not a whole number of steps"):
        cosimulate(ssd, step=3e-3, stop=0.1)


def test_parameter_precedence(tmp_path, c_fmu):
    ssd = two_masses(tmp_path / "sys", c_fmu, x1=1.0)
    (ssd.parent / "far.ssv").write_text(
        '<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" '
        'version="1.0" name="far"><ssv:Parameters>'
        '<ssv:Parameter name="mass1.x0"><ssv:Real value="2000" unit="mm"/></ssv:Parameter>'
        '<ssv:Parameter name="nobody.x"><ssv:Real value="1"/></ssv:Parameter>'
        '</ssv:Parameters><ssv:Units><ssc:Unit xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
        'name="mm"><ssc:BaseUnit m="1" factor="0.001"/></ssc:Unit></ssv:Units></ssv:ParameterSet>')
    assert cosimulate(ssd, step=0.01, stop=0.01).column("mass1.x")[0] == 1.0  # component binding
    scenario = cosimulate(ssd, scenario="far", step=0.01, stop=0.01)
    assert scenario.column("mass1.x")[0] == pytest.approx(2.0)  # scenario over component, mm -> m
    assert "nobody.x" in scenario.summary["ignored_parameters"]
    override = cosimulate(ssd, scenario="far", params=["mass1.x0=3"], step=0.01, stop=0.01)
    assert override.column("mass1.x")[0] == 3.0  # --param over everything
    with pytest.raises(UserError, match="no variable 'x9'"):
        cosimulate(ssd, params=["mass1.x9=3"], step=0.01, stop=0.01)
    with pytest.raises(UserError, match="--scenario near: no such scenario"):
        cosimulate(ssd, scenario="near", step=0.01, stop=0.01)


def test_command_writes_results(tmp_path, c_fmu, capsys):
    ssd = two_masses(tmp_path / "sys", c_fmu, stop=0.05)
    out = tmp_path / "o"
    assert main(["run", "--ssp", str(ssd.parent), "--step", "0.01", "--algorithm", "gauss-seidel",
                 "--out", str(out)]) == 0
    header = (out / "result.csv").read_text().splitlines()[0].split(",")
    assert header == ["time", "mass1.x", "mass1.v", "mass2.x", "mass2.v", "spring.F1", "spring.F2"]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["steps"] == 5 and summary["stop"] == 0.05 and summary["algorithm"] == "gauss-seidel"
    assert summary["timing"]["spring"]["calls"] == 5 and summary["real_time_factor"] > 0
    for key in ("doStep_s", "get_s", "set_s"):
        assert summary["timing"]["mass1"][key] >= 0


def test_profile_renames_and_adds_columns(tmp_path, c_fmu):
    class Profile:
        def record(self, spec):
            return ["mass1.x", "mass2.x"]

        def columns(self, names, data):
            names = ["x1" if n == "mass1.x" else n for n in names]
            gap = data[:, names.index("x1")] - data[:, names.index("mass2.x")]
            return names + ["gap"], np.column_stack([data, gap])

        def metrics(self, names, data, parameters):
            return {"gap_max": float(np.max(np.abs(data[:, names.index("gap")]))), "x0": parameters["mass1"]["x0"]}

    ssd = two_masses(tmp_path / "sys", c_fmu)
    result = cosimulate(ssd, step=0.01, stop=0.1, profile=Profile(), out=tmp_path / "o")
    assert result.names == ["time", "x1", "mass2.x", "gap"]  # the profile chose what to record
    assert result.summary["gap_max"] == pytest.approx(1.0)
    assert result.summary["x0"] == 1.0  # the metrics see the values the components were given
    assert (tmp_path / "o" / "result.csv").read_text().splitlines()[0].endswith(",gap")


def test_one_connector_rule_for_the_build_replace_and_validate(tmp_path, c_fmu):
    """SSP 1.0: an FMI 2.0 variable's causality must match its connector's kind, so an SSD
    parameter connector naming the FMU's input is refused alike by all three."""
    from flexlambda.cosim.fmu.checks import check_path
    from flexlambda.cosim.master.compatibility import replacement_mismatches
    from flexlambda.cosim.ssp import read_system

    gain = c_fmu("Gain")
    ssd = write_ssd(tmp_path / "sys", {"g": (gain, [("u", "parameter", None), ("y", "output", None)], {})}, [])
    problem = "'u' is a input, the SSD connector is parameter"
    with pytest.raises(UserError, match=f"component 'g' .*{problem}"):
        cosimulate(ssd, step=0.1, stop=0.1)
    assert [f for f in check_path(ssd) if problem in f]
    with read_system(ssd) as spec:
        assert problem in replacement_mismatches(spec.components["g"], gain)
    fits = write_ssd(tmp_path / "ok", {"g": (gain, [("u", "input", None), ("k", "parameter", None)], {})}, [])
    assert cosimulate(fits, step=0.1, stop=0.1).summary["steps"] == 1
    assert not [f for f in check_path(fits) if "the SSD connector is" in f]  # (the schema wants a connection)
    with read_system(fits) as spec:
        assert replacement_mismatches(spec.components["g"], gain) == []


def test_a_coupling_algorithm_is_an_object_chosen_by_name_at_the_edge(tmp_path, c_fmu):
    from flexlambda.cosim.master.algorithms import ALGORITHMS, GaussSeidel, Iterative, coupling

    ssd = two_masses(tmp_path / "sys", c_fmu, d=0.3)
    assert list(ALGORITHMS) == ["jacobi", "gauss-seidel", "iterative"]
    by_name = cosimulate(ssd, step=1e-2, stop=0.5, algorithm="gauss-seidel")
    by_object = cosimulate(ssd, step=1e-2, stop=0.5, algorithm=GaussSeidel())
    assert np.array_equal(by_name.data, by_object.data) and by_object.summary["algorithm"] == "gauss-seidel"
    strict = cosimulate(ssd, step=1e-2, stop=0.5, algorithm=coupling("iterative", tolerance=1e-14, max_iterations=50))
    loose = cosimulate(ssd, step=1e-2, stop=0.5, algorithm=Iterative(tolerance=1e-2))
    assert strict.summary["iterations_total"] > loose.summary["iterations_total"] >= 50
    with pytest.raises(UserError, match="unknown algorithm 'newton' \\(choose from jacobi, gauss-seidel, iterative\\)"):
        coupling("newton")


def test_the_core_command_runs_without_the_application(tmp_path, c_fmu):
    import subprocess
    import sys

    ssd = two_masses(tmp_path / "sys", c_fmu, stop=0.05)
    script = ("import sys\nfrom flexlambda.cosim.command_line import main\n"
              f"status = main(['run', '--ssp', {str(ssd)!r}, '--step', '0.01', '--out', {str(tmp_path / 'o')!r}])\n"
              "print(status, sorted(m for m in sys.modules if m.startswith(('flexlambda.robot', 'flexlambda.cli'))))\n")
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert done.stdout.strip().splitlines()[-1] == "0 []", done.stderr[-2000:]
    assert (tmp_path / "o" / "result.csv").is_file()
