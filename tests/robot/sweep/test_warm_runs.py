"""The robot system rerun on its loaded FMUs: each run's result.csv identical to a fresh run's, byte for byte.

Between the runs the parameters a sweep varies change (the plant's EE mass, the friction
level, the controller), and one run fails (vs = 0: the friction FMU discards its first step):
every FMU must rebuild its model from what the next run sets.
"""
import json

import pytest
# The installed pythonfmu in this process before the FMUs run here: each FMU bundles a copy without the
# binaries, which an FMU's first import would make this process's `pythonfmu` (a later FMU build in the
# same test worker then finds no binary to build with).
import pythonfmu.builder  # noqa: F401

from flexlambda.cosim.master.system import CosimulationError
from flexlambda.robot.study.cosim_profile import robot_cosimulate

RUNS = [  # (controller, --param texts)
    ("nlc-dob", []),
    ("nlc-dob", ["plant.m_ee=0.3"]),
    ("nlc-mdob", ["friction.Fc=12.0", "friction.Fs=18.0"]),
    ("nlc-dob", ["friction.vs=0.0"]),  # fails
    ("nlc-dob", []),
]
NOT_RESULTS = ("wall_time_s", "loop_wall_time_s", "real_time_factor", "timing")


def summary(folder) -> str:
    found = json.loads((folder / "summary.json").read_text())
    return json.dumps({key: value for key, value in found.items() if key not in NOT_RESULTS}, sort_keys=True)


@pytest.mark.slow
def test_warm_runs_write_what_fresh_runs_write(robot_fmus, tmp_path):
    ssp = robot_fmus["ssp"]
    for k, (controller, params) in enumerate(RUNS):
        outcomes = []
        for kind, warm in (("warm", True), ("fresh", False)):
            out = tmp_path / f"{kind}{k}"
            try:
                robot_cosimulate(ssp, controller=controller, params=params, scenario="combined", stop=0.2,
                                 out=out, warm=warm)
                outcomes.append("ok")
            except CosimulationError as exc:
                outcomes.append(str(exc))
        assert outcomes[0] == outcomes[1], (k, outcomes)
        assert (outcomes[0] == "ok") == (k != 3)
        warm_dir, fresh_dir = tmp_path / f"warm{k}", tmp_path / f"fresh{k}"
        assert (warm_dir / "result.csv").read_bytes() == (fresh_dir / "result.csv").read_bytes(), k
        assert summary(warm_dir) == summary(fresh_dir), k
