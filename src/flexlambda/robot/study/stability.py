"""When a run on a plant of more modes than the controller models counts as stable.

A one-mode controller on a plant of 2 or 3 modes (``plant.n_modes``) is
*stable* when its run, next to the same run on the one-mode plant:

- finishes: the closed loop does not leave the workspace within the run;
- stays near it: max e-abs at most ``GROWTH`` times the one-mode run's, or
  ``SLACK`` above it where that is more (the sub-millimetre tasks, where a
  multiple of micrometres says little);
- does not ride the drive limit: either drive is at the limit for at most
  ``LIMIT_TIME`` of the run more than in the one-mode run.

bench/bench_plant_modes.py and tests/robot/study/test_plant_modes_stable.py
decide with :func:`instability`; docs/results.md ("A plant of more modes")
quotes the rule.
"""
from __future__ import annotations

GROWTH = 2.0
SLACK = 1e-3        # [m]
LIMIT_TIME = 0.05   # [s]


def error_bound(one_mode: dict) -> float:
    """The largest max e-abs [m] a stable run may have next to the one-mode run (its summary.json)."""
    return max(GROWTH * one_mode["e_abs_max"], one_mode["e_abs_max"] + SLACK)


def instability(summary: dict, one_mode: dict) -> str | None:
    """Why the run with ``summary`` is not stable next to ``one_mode`` (summary.json of each), or None."""
    bound = error_bound(one_mode)
    if not summary["e_abs_max"] <= bound:
        return f"max e-abs {summary['e_abs_max'] * 1e3:.3f} mm > {bound * 1e3:.3f} mm"
    extra = summary["time_at_limit_s"] - one_mode["time_at_limit_s"]
    if extra > LIMIT_TIME:
        return f"{extra * 1e3:.0f} ms more at the drive limit (> {LIMIT_TIME * 1e3:.0f} ms)"
    return None
