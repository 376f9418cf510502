"""The warm worker pool: outcomes, a task that raises, a worker that dies, hangs or is killed, Ctrl-C.

The tasks are Python expressions run by ``eval`` in the workers: the pool runs any
picklable function, and an expression can return, raise, exit its process or sleep.
"""
import os
import signal
import threading
import time

import pytest

from flexlambda.robot.sweep.pool import WorkerPool

EXIT = "__import__('os')._exit(3)"


def outcomes(pool, items) -> dict:
    return {done.item: done for done in pool.run(eval, items)}


def test_values_errors_and_a_dying_worker_each_cost_only_their_own_task():
    with WorkerPool(2) as pool:
        first = set(pool.pids())
        done = outcomes(pool, ["6 * 7", "1 / 0", EXIT, "'x' * 3"])
        assert done["6 * 7"].value == 42 and done["'x' * 3"].value == "xxx"
        assert done["1 / 0"].error == "ZeroDivisionError: division by zero" and not done["1 / 0"].ok
        crashed = done[EXIT]
        assert crashed.value is None and crashed.error is None
        assert crashed.crashed == "the worker process ended with status 3 (each of the 2 times it ran this)"
        assert pool.replaced == 2 and len(pool.pids()) == 2 and set(pool.pids()) != first
        again = outcomes(pool, ["__import__('os').getpid()"])
        assert again["__import__('os').getpid()"].value in pool.pids()  # the replacements serve on


def test_a_task_that_hangs_is_given_up_after_the_timeout_and_its_worker_replaced():
    with WorkerPool(1, retries=0, timeout=1.0) as pool:
        started = time.monotonic()
        done = outcomes(pool, ["__import__('time').sleep(600)", "1 + 1"])
        assert done["__import__('time').sleep(600)"].crashed == \
            "no result within 1 s (it hung) (running this)"
        assert done["1 + 1"].value == 2 and pool.replaced == 1
        assert time.monotonic() - started < 60


def test_a_worker_killed_mid_task_costs_nothing_but_a_rerun():
    with WorkerPool(2) as pool:
        killed = []

        def kill_a_busy_worker():
            deadline = time.monotonic() + 30
            while not killed and time.monotonic() < deadline:
                busy = pool.busy_pids()
                if busy:
                    time.sleep(0.3)  # inside the task
                    os.kill(busy[0], signal.SIGKILL)
                    killed.append(busy[0])
                time.sleep(0.05)
        killer = threading.Thread(target=kill_a_busy_worker)
        killer.start()
        items = [f"__import__('time').sleep(1.0) or {k}" for k in range(4)]
        done = outcomes(pool, items)
        killer.join()
        assert killed and pool.replaced == 1
        assert sorted(d.value for d in done.values()) == [0, 1, 2, 3] and all(d.ok for d in done.values())
        assert killed[0] not in pool.pids()


def test_a_task_stopped_by_ctrl_c_has_no_outcome():
    with WorkerPool(1) as pool:
        outcomes(pool, ["0"])  # the worker is up: the signal reaches it inside the task
        threading.Timer(1.0, lambda: [os.kill(pid, signal.SIGINT) for pid in pool.busy_pids()]).start()
        done = outcomes(pool, ["__import__('time').sleep(30)"])
        assert done["__import__('time').sleep(30)"].interrupted


def test_no_workers_is_refused():
    with pytest.raises(ValueError, match="at least one worker"):
        WorkerPool(0)
