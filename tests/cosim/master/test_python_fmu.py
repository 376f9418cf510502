"""A Python FMU (pythonfmu) next to a C FMU in the master, and a clean interpreter exit after runs."""
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from flexlambda.cosim.master.run import cosimulate

from cosim_ssd import MASS, write_ssd

SOURCE = textwrap.dedent('''
    from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


    class PySpring(Fmi2Slave):
        """F = -k x, a spring to the ground, computed at each step."""

        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            self.k = 4.0
            self.x = 0.0
            self.F = 0.0
            self.register_variable(Real("k", causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.tunable))
            self.register_variable(Real("x", causality=Fmi2Causality.input))
            self.register_variable(Real("F", causality=Fmi2Causality.output))

        def exit_initialization_mode(self):
            self.F = -self.k * self.x

        def do_step(self, current_time, step_size):
            self.F = -self.k * self.x
            return True
''')


@pytest.fixture(scope="session")
def py_spring(tmp_path_factory):
    pytest.importorskip("pythonfmu")
    work = tmp_path_factory.mktemp("pyfmu")
    (work / "PySpring.py").write_text(SOURCE)
    subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", str(work / "PySpring.py"), "-d", str(work)],
                   check=True, capture_output=True)
    return work / "PySpring.fmu"


@pytest.fixture
def oscillator(tmp_path, c_fmu, py_spring):
    return write_ssd(tmp_path / "sys", {
        "mass": (c_fmu("Mass"), MASS, {"x0": 1.0}),
        "spring": (py_spring, [("x", "input", None), ("F", "output", None)], {"k": 4.0}),
    }, [("mass.x", "spring.x"), ("spring.F", "mass.F")], stop=1.0)


def test_python_fmu_runs_in_the_master(oscillator):
    result = cosimulate(oscillator, step=1e-3, algorithm="gauss-seidel")
    t = result.column("time")
    assert np.max(np.abs(result.column("mass.x") - np.cos(2 * t))) < 5e-3


@pytest.mark.slow
def test_interpreter_exits_cleanly_after_runs(oscillator, tmp_path):
    script = (f"from flexlambda.cosim.master.run import cosimulate\n"
              f"for _ in range(3): cosimulate({str(oscillator)!r}, step=1e-3, stop=0.2)\n")
    for _ in range(3):
        done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
        assert done.returncode == 0, done.stderr[-500:]


@pytest.mark.parametrize("native, signame, text", [("1", "SIGINT", "Ctrl-C"), ("0", "SIGINT", "Ctrl-C"),
                                                   ("1", "SIGTERM", "SIGTERM"), ("0", "SIGHUP", "SIGHUP")],
                         ids=["compiled-loop-sigint", "python-loop-sigint", "compiled-loop-sigterm",
                              "python-loop-sighup"])
@pytest.mark.slow
def test_a_stop_signal_stops_between_steps_and_keeps_the_rows(oscillator, tmp_path, native, signame, text):
    """SIGINT, SIGTERM or SIGHUP mid-run: a one-line reason, the rows so far, the FMUs freed, the shell's
    exit status for the signal (128 + its number), a clean exit (no abort)."""
    import json
    import os
    import signal
    import time

    out = tmp_path / "o"
    marker = tmp_path / "started"
    script = textwrap.dedent(f"""
        import sys
        from flexlambda.cosim.command_line import main
        from flexlambda.cosim.master import algorithms
        run_steps = algorithms.run_steps

        def announced(*args, **kwargs):  # tell the test the loop has started
            open({str(marker)!r}, "w").close()
            return run_steps(*args, **kwargs)
        algorithms.run_steps = announced
        import flexlambda.cosim.master.run as run
        run.run_steps = announced
        sys.exit(main(["run", "--ssp", {str(oscillator)!r}, "--step", "1e-4", "--stop", "300",
                       "--out", {str(out)!r}]))
    """)
    child = subprocess.Popen([sys.executable, "-c", script], stderr=subprocess.PIPE, text=True,
                             env={**os.environ, "FLEXLAMBDA_NATIVE_LOOP": native})
    deadline = time.monotonic() + 60
    while not marker.exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(0.5)
    signum = getattr(signal, signame)
    child.send_signal(signum)
    _, err = child.communicate(timeout=60)
    assert child.returncode == 128 + signum, err[-2000:]  # one line, not a traceback or an abort
    assert err.strip().count("\n") == 0 and f"interrupted ({text})" in err
    summary = json.loads((out / "summary.json").read_text())
    rows = np.loadtxt(out / "result.csv", delimiter=",", skiprows=1)
    assert 0 < summary["steps"] < 3e6 and len(rows) == summary["steps"] + 1
    assert "interrupted" in summary["error"]
