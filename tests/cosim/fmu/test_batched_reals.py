"""StatefulSlave's batched get_real/set_real through pythonfmu's C wrapper, as the master hosts an FMU.

The fast paths (the last batch again; hosted, a whole slot list handed out or
replaced) must give what the generic ones give for any batch: in another
order, a subset, mixed with a variable outside the lists, a set of part of
the inputs after one of all of them. And an exception inside a hosted call
still never reaches the wrapper: it is logged, and the next step fails.
"""
import importlib.util

import pytest

from flexlambda.cosim.master.component import ComponentError
from flexlambda.cosim.master.fmu_component import LocalFMU
from fmu_helpers import SLAVES


@pytest.fixture(scope="module")
def slots_fmu(tmp_path_factory):
    from flexlambda.cosim.fmu.builder import build_fmu

    return build_fmu(SLAVES / "Slots.py", tmp_path_factory.mktemp("slots"))


@pytest.fixture
def hosted(slots_fmu):
    fmu = LocalFMU("slots", slots_fmu)
    fmu.instantiate()
    fmu.setup_experiment(0.0)
    fmu.enter_initialization_mode()
    fmu.exit_initialization_mode()
    yield fmu
    fmu.terminate()
    fmu.free()


def refs(fmu, *names):
    return [fmu.variables[name].value_reference for name in names]


def expected_outputs(u, t):
    return {"y1": u[0] + 1 + t, "y2": u[1] + 2 + t, "y3": u[2] + 3 + t, "c": sum(u)}


def test_any_batch_of_outputs_gives_its_values(hosted):
    fmu = hosted
    inputs = refs(fmu, "u1", "u2", "u3")
    read_all = fmu.real_reader(refs(fmu, "y1", "y2", "y3"))  # the master's path: one ctypes call per batch
    assert fmu.get_real(refs(fmu, "y1", "y2", "y3")) == [0.0, 0.0, 0.0]
    u = [1.0, 2.0, 3.0]
    fmu.set_real(inputs, u)
    assert fmu.get_real(refs(fmu, "y2", "y1")) == [20.0, 10.0]  # computed before the first step
    batches = [("y1", "y2", "y3"), ("y1", "y2", "y3"), ("y3", "y1"), ("y2",), ("y1", "y2", "y3", "c"),
               ("c", "y3"), ("y2", "y3"), ("y1", "y2", "y3")]
    h = 0.1
    for k in range(4):
        fmu.do_step(k * h, h)
        want = expected_outputs(u, k * h + h)
        for names in batches:
            assert fmu.get_real(refs(fmu, *names)) == [want[n] for n in names], names
        assert list(read_all()) == [want["y1"], want["y2"], want["y3"]]
        assert list(read_all()) == [want["y1"], want["y2"], want["y3"]]


def test_sets_of_all_or_part_of_the_inputs(hosted):
    fmu = hosted
    inputs = refs(fmu, "u1", "u2", "u3")
    write_all = fmu.real_writer(inputs)
    fmu.set_real(inputs, [1.0, 2.0, 3.0])
    fmu.set_real(refs(fmu, "u2"), [20.0])
    assert fmu.get_real(inputs) == [1.0, 20.0, 3.0]
    fmu.set_real(refs(fmu, "u3", "u1"), [30.0, 10.0])
    assert fmu.get_real(inputs) == [10.0, 20.0, 30.0]
    fmu.set_real(inputs, [4.0, 5.0, 6.0])
    fmu.set_real(inputs, [7.0, 8.0, 9.0])  # the same batch again: the fast path
    assert fmu.get_real(inputs) == [7.0, 8.0, 9.0]
    fmu.set_real(refs(fmu, "u1"), [70.0])  # part of a list that a whole set replaced
    assert fmu.get_real(refs(fmu, "u3", "u2", "u1")) == [9.0, 8.0, 70.0]
    fmu.do_step(0.0, 0.5)
    assert fmu.get_real(refs(fmu, "y1", "y2", "y3", "c")) == list(expected_outputs([70.0, 8.0, 9.0], 0.5).values())
    for u in ([1.5, 2.5, 3.5], [-1.0, 0.0, 1.0]):  # the master's writer: the same buffer each step
        write_all.buffer[:] = u
        write_all(write_all.buffer)
        assert fmu.get_real(inputs) == u
    fmu.do_step(0.5, 0.5)
    assert fmu.get_real(refs(fmu, "y1", "y2", "y3")) == [-1.0 + 1 + 1.0, 0.0 + 2 + 1.0, 1.0 + 3 + 1.0]


@pytest.mark.parametrize("mode, entry_point, provoke", [
    (1, "get_real: RuntimeError: deliberate get failure", lambda fmu: fmu.get_real(refs(fmu, "y1", "y2", "y3"))),
    (1, "get_real: RuntimeError: deliberate get failure", lambda fmu: fmu.get_real(refs(fmu, "y3"))),
    (2, "set_real: TypeError", lambda fmu: fmu.set_real(refs(fmu, "u2"), [1.0])),
    (3, "do_step: RuntimeError: deliberate step failure", lambda fmu: None),
])
def test_an_exception_in_a_hosted_call_is_logged_and_the_next_step_fails(hosted, mode, entry_point, provoke):
    fmu = hosted
    fmu.set_real(refs(fmu, "u1", "u2", "u3"), [1.0, 2.0, 3.0])
    fmu.do_step(0.0, 0.1)
    fmu.get_real(refs(fmu, "y1", "y2", "y3"))  # the fast paths are primed
    fmu.set_integer(refs(fmu, "fail"), [mode])
    result = provoke(fmu)  # no exception reaches the wrapper: fmi2OK, zeros for a failed get
    if mode == 1:
        assert result == [0.0] * len(result)
    with pytest.raises(ComponentError, match="discard") as failed:
        fmu.do_step(0.1, 0.1)
    assert entry_point in str(failed.value)
    with pytest.raises(ComponentError, match="discard"):  # and every later step
        fmu.do_step(0.1, 0.1)


def slave_class():
    spec = importlib.util.spec_from_file_location("Slots_direct", SLAVES / "Slots.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.Slots


def test_outside_an_fmu_values_are_copies_and_exceptions_propagate():
    slave = slave_class()(instance_name="direct")
    vr = {var.name: ref for ref, var in slave.vars.items()}
    inputs, outputs = [vr["u1"], vr["u2"], vr["u3"]], [vr["y1"], vr["y2"], vr["y3"]]
    slave.set_real(inputs, [1.0, 2.0, 3.0])
    slave.do_step(0.0, 1.0)
    first = slave.get_real(outputs)
    assert first == [3.0, 5.0, 7.0]
    first[0] = -1.0  # the caller's list, not the slave's
    assert slave.get_real(outputs) == [3.0, 5.0, 7.0]
    mine = [4.0, 5.0, 6.0]
    slave.set_real(inputs, mine)
    mine[0] = -1.0
    assert slave.get_real(inputs) == [4.0, 5.0, 6.0]
    slave.fail = 3
    with pytest.raises(RuntimeError, match="deliberate step failure"):
        slave.do_step(1.0, 1.0)
    assert slave.time == 1.0  # the failed step did not count


def test_a_writable_slot_list_must_be_a_plain_attribute():
    from pythonfmu import Fmi2Causality, Real

    from flexlambda.cosim.fmu.slave import StatefulSlave

    class Bad(StatefulSlave):
        @property
        def inputs(self):
            return [0.0]

        def do_step(self, current_time, step_size):
            return True

    with pytest.raises(TypeError, match="plain attribute"):
        Bad(instance_name="bad").register_real_slots("inputs", [Real("u", causality=Fmi2Causality.input)],
                                                     writable=True)
