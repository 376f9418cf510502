"""Many consecutive short co-simulations of the robot system, each `flexlambda run` in its own process,
all end with exit status 0: no abort at interpreter shutdown when the Python FMUs are freed and unloaded.

The full check is 200 runs; that takes a few minutes here, so the default is
8 (FLEXLAMBDA_MANY_RUNS=200 for the full count). The runs cycle through the
scenarios and controllers, so 8 runs tear every controller and disturbance path
down twice, and 16 runs make each scenario x controller pair once.
"""
import os
import subprocess
import sys

import pytest

RUNS = int(os.environ.get("FLEXLAMBDA_MANY_RUNS", "8"))
SCENARIOS = ("undisturbed", "friction", "ee_force", "combined")
CONTROLLERS = ("nlc-dob", "fl", "nlc", "nlc-mdob")
STOP, STEP = 0.01, 1e-3

pytestmark = pytest.mark.slow  # long end-to-end runs: not in the fast loop (-m 'not slow')


@pytest.fixture(scope="session")
def archive(robot_fmus):
    return robot_fmus["ssp"]


def run_once(archive, out, index):
    scenario = SCENARIOS[index % len(SCENARIOS)]
    controller = CONTROLLERS[(index + index // len(SCENARIOS)) % len(CONTROLLERS)]  # a new pair each run
    command = [sys.executable, "-c", "import sys; from flexlambda.cli import main; sys.exit(main())", "run",
               "--ssp", str(archive), "--scenario", scenario, "--controller", controller,
               "--stop", str(STOP), "--out", str(out)]
    return scenario, controller, subprocess.run(command, capture_output=True, text=True, timeout=120)


def test_consecutive_runs_all_exit_cleanly(archive, tmp_path):
    failures = []
    for index in range(RUNS):
        out = tmp_path / f"run{index}"
        scenario, controller, result = run_once(archive, out, index)
        rows = (out / "result.csv").read_text().splitlines()[1:] if (out / "result.csv").is_file() else []
        if result.returncode != 0 or len(rows) != round(STOP / STEP) + 1:
            failures.append(f"run {index} ({scenario}, {controller}): exit status {result.returncode}, "
                            f"{len(rows)} rows, stderr: {result.stderr.strip()[-500:]}")
    assert not failures, f"{len(failures)} of {RUNS} runs failed:\n" + "\n".join(failures)
