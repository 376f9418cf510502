"""The paper's figures drawn on forked workers: the jobs' results in order, as drawn serially."""
import os

import pytest

from flexlambda.robot.study import figures


def _square_and_pid(x):
    return x * x, os.getpid()


def _fail(message):
    raise ValueError(message)


def test_the_workers_give_each_jobs_result_in_order():
    jobs = [(_square_and_pid, x) for x in range(7)]
    serial = figures._draw(jobs, 1)
    forked = figures._draw(jobs, 2)
    assert [r for r, _ in forked] == [r for r, _ in serial] == [x * x for x in range(7)]
    assert {pid for _, pid in serial} == {os.getpid()}
    if "fork" in __import__("multiprocessing").get_all_start_methods():
        assert os.getpid() not in {pid for _, pid in forked}  # drawn in the workers
    assert figures._JOBS == []  # nothing of the study kept after the drawing


def test_a_figure_that_fails_fails_the_drawing():
    with pytest.raises(ValueError, match="no data"):
        figures._draw([(_square_and_pid, 1), (_fail, "no data")], 2)
    assert figures._JOBS == []


def _die(_):
    os._exit(3)  # as a crash in native code would


def test_a_worker_that_dies_is_one_clear_error():
    if "fork" not in __import__("multiprocessing").get_all_start_methods():
        pytest.skip("the figures draw in forked workers only where fork exists")
    from flexlambda.cosim.errors import UserError

    with pytest.raises(UserError, match="drawing the figures: a worker process died"):
        figures._draw([(_square_and_pid, 1), (_die, None)], 2)
    assert figures._JOBS == []
