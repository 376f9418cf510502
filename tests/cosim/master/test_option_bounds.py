"""Every numeric option is finite and in range, and no plan is larger than its bound: one line, exit 2.

The option checks come before anything is loaded (the --ssp of those cases
does not exist); the plan bounds (steps, recorded rows) are tried on a small
system of C FMUs, before any step is taken. The cases call the core's command
line in this process (tests/in_process.py); one goes through the application's
``flexlambda`` in a child process, which shares these checks.
"""
import subprocess
import sys

import pytest

from in_process import call_main

from flexlambda.cosim.command_line import main
from cosim_ssd import two_masses


def _refused(done, words):
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2, done.stderr
    assert len(lines) == 1 and words in lines[0], done.stderr
    assert "Traceback" not in done.stderr


RUN_OPTIONS = [
    (["--step", "nan"], "--step nan: expected a finite"),
    (["--step", "inf"], "--step inf: expected a finite"),
    (["--step=-1e-3"], "must be positive"),
    (["--step", "0"], "must be positive"),
    (["--stop", "inf"], "--stop inf: expected a finite"),
    (["--stop", "nan"], "--stop nan: expected a finite"),
    (["--tolerance", "0"], "--tolerance 0"),
    (["--tolerance", "nan"], "--tolerance nan"),
    (["--tolerance", "2"], "--tolerance 2"),
    (["--max-iterations", "0"], "--max-iterations 0"),
    (["--max-iterations", "1000000000"], "--max-iterations 1000000000"),
]


@pytest.mark.parametrize("args, words", RUN_OPTIONS, ids=[" ".join(a) for a, _ in RUN_OPTIONS])
def test_a_run_option_out_of_range_is_refused_before_loading(tmp_path, capsys, args, words):
    _refused(call_main(capsys, main, "run", "--ssp", str(tmp_path / "nowhere"), *args, "--out", str(tmp_path / "out")),
             words)
    assert not (tmp_path / "out").exists()


def test_the_applications_run_refuses_the_same_way_in_its_own_process(tmp_path):
    args, words = RUN_OPTIONS[0]
    _refused(subprocess.run([sys.executable, "-m", "flexlambda.cli", "run", *args, "--out", str(tmp_path / "out")],
                            capture_output=True, text=True, timeout=60), words)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("args, env, words", [
    (["--stop", "1e12"], {}, "FLEXLAMBDA_MAX_STEPS"),
    (["--step", "1e-300", "--stop", "1e300"], {}, "inf is more than the limit"),
    (["--stop", "1"], {"FLEXLAMBDA_MAX_STEPS": "100"}, "1000 is more than the limit of 100"),
    # the command line streams its rows: what it holds is one chunk (0.1 s of simulated time)
    (["--stop", "1"], {"FLEXLAMBDA_MAX_RECORD_BYTES": "1000"}, "FLEXLAMBDA_MAX_RECORD_BYTES"),
    (["--multiple", "mass1=nan"], {}, "whole number"),
    (["--multiple", "mass1=0"], {}, "positive whole number"),
    (["--stop", "1"], {"FLEXLAMBDA_MAX_STEPS": "lots"}, "FLEXLAMBDA_MAX_STEPS='lots' is not a whole number"),
])
def test_a_plan_above_its_bound_is_refused_before_a_step(tmp_path, capsys, c_fmu, args, env, words):
    ssd = two_masses(tmp_path, c_fmu)
    _refused(call_main(capsys, main, "run", "--ssp", str(ssd), "--step", "1e-3", *args, "--out", str(tmp_path / "out"),
                        env=env), words)
    assert not (tmp_path / "out" / "result.csv").exists()


@pytest.mark.parametrize("args, words", [
    (["--port", "70000"], "is not a TCP port"),
    (["--port", "-1"], "is not a TCP port"),
    (["--session-timeout", "nan"], "--session-timeout nan"),
    (["--session-timeout", "0"], "--session-timeout 0"),
    (["--session-timeout", "inf"], "--session-timeout inf"),
])
def test_a_serve_option_out_of_range_is_refused(capsys, c_fmu, args, words):
    port = [] if "--port" in args else ["--port", "0"]
    _refused(call_main(capsys, main, "serve", str(c_fmu("Mass")), *port, *args), words)
