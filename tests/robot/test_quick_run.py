"""A quick ``flexlambda run``: what it computes once is kept in the user's cache (the strip's modes, the
system's key, the FMUs' extractions), read back unchanged, and a run from the caches writes what a run
that filled them wrote."""
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from flexlambda.robot import project
from flexlambda.robot.model.beam import Strip, StripFE
from flexlambda.robot.parameters import load_parameter_set, plain_values

# Imported only where a rare path runs: none of them by a run whose caches hit.
RARE = ("scipy", "matplotlib", "dask", "distributed", "zmq")

RUN_AND_LIST_MODULES = """
import json, sys
from flexlambda.cli import main
status = main(sys.argv[1:])
print(json.dumps(sorted(sys.modules)), file=sys.stderr)
sys.exit(status)
"""


def robot_parameters() -> dict:
    return plain_values(load_parameter_set("robot"))


@pytest.fixture
def own_cache(tmp_path, monkeypatch):
    monkeypatch.setenv(project.CACHE_ENV, str(tmp_path / "cache"))
    return tmp_path / "cache"


def test_the_modes_read_from_the_cache_are_the_computed_ones(own_cache):
    fe = StripFE(Strip.from_parameters(robot_parameters()), 24)
    computed = fe.modes(3)
    kept = list(own_cache.glob("modes-*.npz"))
    assert len(kept) == 1
    again = StripFE(Strip.from_parameters(robot_parameters()), 24).modes(3)
    for a, b in zip(computed, again):
        assert a.tobytes() == b.tobytes()
    assert StripFE(Strip.from_parameters(robot_parameters()), 24).modes(2)[0].shape == (2,)  # its own entry
    assert len(list(own_cache.glob("modes-*.npz"))) == 2
    kept[0].write_bytes(b"cut")  # an unreadable file is computed anew (and replaced)
    for a, b in zip(computed, StripFE(Strip.from_parameters(robot_parameters()), 24).modes(3)):
        assert a.tobytes() == b.tobytes()
    with np.load(kept[0]) as data:
        assert data["omega"].tobytes() == computed[0].tobytes()


def test_the_key_from_the_index_is_the_content_key(own_cache):
    ssp, fmus = project.ssp_dir(), project.fmus_dir()
    key = project.system_key(ssp, fmus)
    assert key == project._content_key(ssp, fmus)
    (index,) = (own_cache / "system-keys").iterdir()
    assert index.read_text() == key and project.system_key(ssp, fmus) == key
    index.write_text("not a key")
    assert project.system_key(ssp, fmus) == key and index.read_text() == key


def _run(ssp: Path, out: Path, cache: Path) -> set[str]:
    """``flexlambda run`` of the combined task in a fresh interpreter; the modules it imported."""
    env = {**os.environ, project.CACHE_ENV: str(cache)}
    done = subprocess.run([sys.executable, "-c", RUN_AND_LIST_MODULES, "run", "--scenario", "combined",
                           "--controller", "nlc-dob", "--ssp", str(ssp), "--out", str(out)],
                          capture_output=True, text=True, timeout=300, env=env)
    assert done.returncode == 0, done.stderr
    return set(json.loads(done.stderr.strip().splitlines()[-1]))


@pytest.mark.slow
def test_a_run_from_the_caches_imports_no_rare_module_and_writes_the_same_result(robot_fmus, tmp_path):
    cache = tmp_path / "cache"
    cold = _run(robot_fmus["ssp"], tmp_path / "cold", cache)
    assert "scipy.linalg" in cold  # the strip's modes were computed: the cache was empty
    kept = sorted(p.name for p in (cache / "fmus").iterdir() if p.is_dir())
    assert len(kept) == 5  # the four FMUs' extractions and the .ssp's copy
    warm = _run(robot_fmus["ssp"], tmp_path / "warm", cache)
    assert not {name.split(".")[0] for name in warm} & set(RARE)
    # no XML parsed by lxml: the SSP files by the standard library's, the FMUs' interfaces kept beside them
    assert "lxml" in cold and "lxml" not in warm
    assert sorted(p.name for p in (cache / "fmus").iterdir() if p.is_dir()) == kept
    assert (tmp_path / "warm" / "result.csv").read_bytes() == (tmp_path / "cold" / "result.csv").read_bytes()
    summaries = [json.loads((tmp_path / run / "summary.json").read_text()) for run in ("cold", "warm")]
    assert summaries[0]["completed"] and summaries[1]["e_abs_max"] == summaries[0]["e_abs_max"]


@pytest.mark.slow
def test_the_console_script_ends_a_run_with_its_status_and_its_output(robot_fmus, tmp_path):
    command = [sys.executable, "-m", "flexlambda.cli", "run", "--scenario", "combined", "--controller", "nlc-dob",
               "--ssp", str(robot_fmus["ssp"]), "--stop", "0.05", "--out", str(tmp_path / "run")]
    done = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("50 steps") and done.stdout.endswith(f"results in {tmp_path / 'run'}\n")
    rows = (tmp_path / "run" / "result.csv").read_text().splitlines()
    assert len(rows) == 52 and json.loads((tmp_path / "run" / "summary.json").read_text())["completed"]
    failed = subprocess.run(command[:-2] + ["--stop", "-1"] + command[-2:], capture_output=True, text=True,
                            timeout=300)
    assert failed.returncode == 2 and len(failed.stderr.strip().splitlines()) == 1
