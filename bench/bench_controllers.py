"""Cost of one sample of each controller, in this process (no FMU around it).

    python bench/bench_controllers.py [--samples 900] [--repeat 5]

Every controller of the combined task is built from the project's parameter
sets and its ``update`` timed over consecutive sample instants along its
feedforward table, with the measured state perturbed (q by 1e-5, q' by 1e-3,
normal, seed 1) so that the feedback acts; ``desired`` is timed at the same
instants. Each figure is the best of --repeat passes, each on a fresh
controller (the machine is shared; the least disturbed pass counts).
docs/control.md ("Cost per sample") quotes these figures.
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from flexlambda.robot.control.controllers import KINDS, build_controller
from flexlambda.robot.study.system import component_parameters


def sample_states(controller, samples: int, rng) -> list[tuple[float, np.ndarray, np.ndarray]]:
    table, h = controller.table, controller.h
    per = int(round(h / table.dt))
    states = []
    for k in range(samples):
        i = min(k * per, len(table.t) - 1)
        q = table.q[i] + rng.normal(scale=1e-5, size=table.q.shape[1])
        qd = table.qd[i] + rng.normal(scale=1e-3, size=table.q.shape[1])
        states.append((k * h, q, qd))
    return states


def best_pass(params: dict, states, method: str, repeat: int) -> float:
    """Seconds per call of ``method`` (update or desired), the best of ``repeat`` passes."""
    best = float("inf")
    for _ in range(repeat):
        controller = build_controller(params)
        perf = time.perf_counter
        if method == "update":
            update = controller.update
            start = perf()
            for t, q, qd in states:
                update(t, q, qd)
        else:
            desired = controller.desired
            start = perf()
            for t, _, _ in states:
                desired(t)
        best = min(best, (perf() - start) / len(states))
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=900)
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    print(f"us per sample, combined task, {args.samples} samples, best of {args.repeat}")
    print(f"{'controller':12s} {'update':>8s} {'desired':>8s}")
    for kind in KINDS:
        params = component_parameters("combined", kind)["controller"]
        states = sample_states(build_controller(params), args.samples, np.random.default_rng(1))
        update = best_pass(params, states, "update", args.repeat)
        desired = best_pass(params, states, "desired", args.repeat)
        print(f"{kind:12s} {update * 1e6:8.1f} {desired * 1e6:8.1f}")


if __name__ == "__main__":
    main()
