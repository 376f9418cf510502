"""Cost of the feedforward for the paper's trajectory (target: <= 2 s).

    python bench/bench_feedforward.py

The flexible feedforward (stable inversion by a boundary value problem), the
rigid baseline, and a cache hit of feedforward() in a fresh cache folder.
"""
from __future__ import annotations

import tempfile
import time
from pathlib import Path

from flexlambda.robot.control.feedforward import feedforward, flexible_feedforward, rigid_feedforward
from flexlambda.robot.control.trajectory import Trajectory, TrajectoryParameters
from flexlambda.robot.model.robot import RobotModel
from flexlambda.robot.parameters import load_parameter_set


def paper_trajectory(model):
    """The task of the parameter sets: from the robot's start point (robot.ssv) to the controller's end."""
    return Trajectory(TrajectoryParameters.from_mapping({**model.params, **load_parameter_set("controller")}))


T_STOP = 0.9


def timed(fn, repeat: int = 3) -> float:
    best = float("inf")
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return best


def main() -> None:
    model = RobotModel(load_parameter_set("robot"))
    trajectory = paper_trajectory(model)
    print(f"feedforward for the paper's trajectory on [0, {T_STOP}] s, grid 0.1 ms (best of 3):")
    t_flex = timed(lambda: flexible_feedforward(model, trajectory, T_STOP))
    print(f"  flexible (stable inversion)   {t_flex:7.3f} s   target <= 2 s")
    t_rigid = timed(lambda: rigid_feedforward(model, trajectory, T_STOP))
    print(f"  rigid baseline                {t_rigid:7.3f} s")
    with tempfile.TemporaryDirectory() as folder:
        cache = Path(folder)
        miss = timed(lambda: feedforward(model, trajectory, T_STOP, cache=cache), repeat=1)
        hit = timed(lambda: feedforward(model, trajectory, T_STOP, cache=cache), repeat=5)
    print(f"  feedforward(), cache miss     {miss:7.3f} s (computes and stores)")
    print(f"  feedforward(), cache hit      {1e3 * hit:7.2f} ms")


if __name__ == "__main__":
    main()
