"""The test tree as the source tree: the core's tests pass with no module of the application."""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parent


@pytest.mark.slow
def test_the_core_tests_pass_without_the_application(tmp_path):
    report = tmp_path / "report.json"
    env = {**os.environ, "CORE_GUARD_REPORT": str(report),
           "PYTHONPATH": os.pathsep.join(filter(None, [str(TESTS), os.environ.get("PYTHONPATH")]))}
    # One process (no xdist): its sys.modules is the whole run's.
    run = subprocess.run([sys.executable, "-m", "pytest", str(TESTS / "cosim"), "-q", "-p", "core_guard",
                          "-p", "no:xdist"],
                         cwd=TESTS.parent, env=env, capture_output=True, text=True, timeout=900)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-2000:]
    result = json.loads(report.read_text())
    assert result["application_modules"] == []
    assert result["failed"] == 0 and result["collected"] >= 100
