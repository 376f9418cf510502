"""The C get_real/set_real that a hosted StatefulSlave binds to its whole-list batches (cosim/pythonfmu_compat/kernel/batch_calls.c).

A bound function hands out or replaces one list attribute for exactly its
batch and sends everything else to the Python method; it never raises
where the method would not, and it does not keep its slave alive.
"""
import gc
import importlib.util
import weakref

import pytest

from flexlambda.cosim.fmu import slave as slave_module
from flexlambda.cosim.pythonfmu_compat import _batch_calls
from fmu_helpers import SLAVES


class Owner:
    def __init__(self):
        self.values = [1.0, 2.0]
        self.calls = []

    def fallback(self, *args):
        self.calls.append(args)
        return "fallback"

    @property
    def failing(self):
        raise RuntimeError("no list today")


def test_a_get_of_its_batch_hands_out_the_list_and_anything_else_goes_to_the_fallback():
    owner = Owner()
    get = _batch_calls.bind("get", [3, 4], owner, "values", Owner.fallback)
    assert get([3, 4]) is owner.values
    others = [[4, 3], [3], [3, 4, 5], (3, 4), [3.0, 4], [3, 2 ** 70]]
    for vrs in others:
        assert get(vrs) == "fallback"
    assert owner.calls == [(vrs,) for vrs in others]
    owner.calls.clear()
    owner.values = [1.0]  # not the batch's length
    assert get([3, 4]) == "fallback"
    owner.values = (1.0, 2.0)  # not a list
    assert get([3, 4]) == "fallback"
    failing = _batch_calls.bind("get", [3, 4], owner, "failing", Owner.fallback)
    assert failing([3, 4]) == "fallback"  # the attribute's exception is cleared; the method decides
    assert owner.calls == [([3, 4],)] * 3


def test_a_set_of_its_batch_replaces_the_list_and_anything_else_goes_to_the_fallback():
    owner = Owner()
    put = _batch_calls.bind("set", (7, 8), owner, "values", Owner.fallback)
    new = [5.0, 6.0]
    assert put([7, 8], new) is None
    assert owner.values is new
    assert put([7, 8], [1.0]) == "fallback"
    assert put([8, 7], [1.0, 2.0]) == "fallback"
    assert put([7, 8], (1.0, 2.0)) == "fallback"
    assert owner.values is new
    assert len(owner.calls) == 3


def test_bind_refuses_what_it_cannot_bind():
    owner = Owner()
    with pytest.raises(ValueError, match="'get' or 'set'"):
        _batch_calls.bind("got", [1], owner, "values", Owner.fallback)
    with pytest.raises(TypeError, match="callable"):
        _batch_calls.bind("get", [1], owner, "values", None)
    with pytest.raises(TypeError):
        _batch_calls.bind("get", [1, "two"], owner, "values", Owner.fallback)
    with pytest.raises(TypeError):  # no weak reference to an int
        _batch_calls.bind("get", [1], 5, "values", Owner.fallback)


def test_a_bound_function_in_its_slaves_dict_does_not_keep_the_slave_alive():
    owner = Owner()
    owner.get_real = get = _batch_calls.bind("get", [1, 2], owner, "values", Owner.fallback)
    owner.set_real = put = _batch_calls.bind("set", [1, 2], owner, "values", Owner.fallback)
    alive = weakref.ref(owner)
    del owner
    gc.collect()
    assert alive() is None
    assert get([1, 2]) == [0.0, 0.0] and put([1, 2], [0.0, 0.0]) is None  # no exception, even then


def hosted_slots(monkeypatch, compiled: bool):
    """The Slots test slave as pythonfmu's wrapper makes it (it passes a logger), called the same way."""
    if not compiled:
        monkeypatch.setattr(slave_module, "_batch_calls", None)
    spec = importlib.util.spec_from_file_location("Slots_batch_calls", SLAVES / "Slots.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.Slots(instance_name="hosted", logger=None)


@pytest.mark.parametrize("compiled", [True, False])
def test_a_hosted_slave_gives_the_same_values_with_and_without_the_compiled_calls(monkeypatch, compiled):
    slots = hosted_slots(monkeypatch, compiled)
    vr = {var.name: ref for ref, var in slots.vars.items()}
    inputs, outputs = [vr["u1"], vr["u2"], vr["u3"]], [vr["y1"], vr["y2"], vr["y3"]]
    assert slots.get_real(outputs) == [0.0, 0.0, 0.0]
    for k, u in enumerate(([1.0, 2.0, 3.0], [4.0, 5.0, 6.0], [-1.0, 0.0, 1.0])):
        slots.set_real(inputs, list(u))
        assert slots.inputs == u
        slots.do_step(float(k), 1.0)
        t = k + 1.0
        assert slots.get_real(outputs) == [u[0] + 1 + t, u[1] + 2 + t, u[2] + 3 + t]
        assert slots.get_real([vr["y3"], vr["y1"]]) == [u[2] + 3 + t, u[0] + 1 + t]  # another batch
        assert slots.get_real(outputs) == [u[0] + 1 + t, u[1] + 2 + t, u[2] + 3 + t]
        slots.set_real([vr["u2"]], [9.0])  # part of the list
        assert slots.get_real(inputs) == [u[0], 9.0, u[2]]
    # The compiled functions are really the ones called (and only when built).
    assert ("get_real" in vars(slots)) == compiled and ("set_real" in vars(slots)) == compiled
    slots.fail = 1
    slots.__dict__.pop("outputs")
    assert slots.get_real(outputs) == [0.0, 0.0, 0.0]  # the failure is caught and logged
    assert "deliberate get failure" in slots._failure
    assert slots.do_step(3.0, 1.0) is False


def test_a_subclass_that_overrides_get_real_keeps_its_own(monkeypatch):
    base = type(hosted_slots(monkeypatch, True))

    class Counting(base):
        def get_real(self, vrs):
            self.counted = getattr(self, "counted", 0) + 1
            return super().get_real(vrs)

    slots = Counting(instance_name="hosted", logger=None)
    outputs = [ref for ref, var in slots.vars.items() if var.name in ("y1", "y2", "y3")]
    for _ in range(3):
        slots.get_real(outputs)
    assert slots.counted == 3 and "get_real" not in vars(slots)
