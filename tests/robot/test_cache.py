"""robot/cache.py's cached_arrays: computed once, stored, read back once per process, handed out as copies."""
import os

import numpy as np

from flexlambda.robot.cache import cached_arrays


def test_arrays_are_computed_once_and_read_back_as_copies(tmp_path):
    path = tmp_path / "table.npz"
    calls = []

    def compute():
        calls.append(1)
        return {"a": np.arange(4.0), "b": np.eye(2)}

    first = cached_arrays(path, compute)
    assert path.is_file() and len(calls) == 1
    second = cached_arrays(path, compute)
    assert len(calls) == 1 and np.array_equal(second["a"], first["a"]) and np.array_equal(second["b"], np.eye(2))
    second["a"][0] = 99.0  # a caller's copy: the next read does not see it
    assert cached_arrays(path, compute)["a"][0] == 0.0


def test_a_replaced_file_is_read_anew(tmp_path):
    path = tmp_path / "table.npz"
    cached_arrays(path, lambda: {"a": np.zeros(3)})
    assert cached_arrays(path, lambda: {"a": np.ones(3)})["a"].sum() == 0.0  # the stored one
    other = tmp_path / "other.npz"
    np.savez(other, a=np.full(5, 2.0))
    os.replace(other, path)  # as another process's write lands
    assert np.array_equal(cached_arrays(path, lambda: {"a": np.ones(3)})["a"], np.full(5, 2.0))


def test_an_unreadable_file_is_computed_anew_and_none_is_not_stored(tmp_path):
    path = tmp_path / "table.npz"
    path.write_bytes(b"not an archive")
    assert np.array_equal(cached_arrays(path, lambda: {"a": np.ones(2)})["a"], np.ones(2))
    assert np.array_equal(cached_arrays(path, lambda: {"a": np.zeros(2)})["a"], np.ones(2))  # stored now
    assert np.array_equal(cached_arrays(None, lambda: {"a": np.full(2, 3.0)})["a"], np.full(2, 3.0))


def test_a_process_keeps_only_the_latest_files(tmp_path):
    from flexlambda.robot import cache

    for k in range(cache._READ_KEPT + 5):
        cached_arrays(tmp_path / f"t{k}.npz", lambda: {"a": np.zeros(1)})
        cached_arrays(tmp_path / f"t{k}.npz", lambda: {"a": np.ones(1)})
    assert len(cache._read) <= cache._READ_KEPT
    assert tmp_path / f"t{cache._READ_KEPT + 4}.npz" in cache._read
