"""Roll an FMU back mid-run with get/set state and with serialize/deserialize: the replay is identical."""
import json

from fmu_helpers import run_isolated

ROLLBACK = """
import json
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

md = read_model_description(sys.argv[1])
unzipped = extract(sys.argv[1])
vr = {v.name: v.valueReference for v in md.modelVariables}

def instance(name):
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName=name)
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    return fmu

def run(fmu, start, stop, h=0.01):
    out = []
    for k in range(start, stop):
        fmu.setReal([vr["u"]], [float((k * 7) % 5) - 2.0])  # a history the hidden state remembers
        fmu.doStep(k * h, h)
        out.append(fmu.getReal([vr["y"], vr["yu"]]))
    return out

fmu = instance("first")
run(fmu, 0, 50)
state = fmu.getFMUstate()
blob = fmu.serializeFMUstate(state)
first = run(fmu, 50, 100)

fmu.setFMUstate(state)
replay = run(fmu, 50, 100)

restored = fmu.deSerializeFMUstate(blob)
fmu.setFMUstate(restored)
replay_serialized = run(fmu, 50, 100)

other = instance("second")  # a fresh instance continues from the serialized state
other.setFMUstate(other.deSerializeFMUstate(blob))
replay_other = run(other, 50, 100)

for f in (fmu, other):
    f.terminate()
    f.freeInstance()
print(json.dumps({"first": first, "replay": replay, "serialized": replay_serialized, "other": replay_other,
                  "blob_size": len(blob)}))
"""


def test_rollback_replays_identically(integrator_fmu):
    result = run_isolated(ROLLBACK, str(integrator_fmu))
    assert result.returncode == 0, result.stderr
    runs = json.loads(result.stdout)
    assert runs["replay"] == runs["first"]
    assert runs["serialized"] == runs["first"]
    assert runs["other"] == runs["first"]
    assert runs["blob_size"] > 0


def test_hidden_state_is_what_makes_the_replay_identical():
    """Only the registered variables restored (pythonfmu's own state) gives a different replay."""
    from fmu_helpers import SLAVES
    import importlib.util

    spec = importlib.util.spec_from_file_location("Integrator_direct", SLAVES / "Integrator.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    slave = module.Integrator(instance_name="direct")
    inputs = [float((k * 7) % 5) - 2.0 for k in range(100)]

    def run(start, stop):
        out = []
        for k in range(start, stop):
            slave.set_real([0], [inputs[k]])
            slave.do_step(k * 0.01, 0.01)
            out.append(slave.get_real([2, 3]))
        return out

    run(0, 50)
    complete = slave._get_fmu_state()
    registered_only = {k: v for k, v in complete.items() if k.startswith("var:")}
    first = run(50, 100)
    slave._set_fmu_state(complete)
    assert run(50, 100) == first
    for key, value in registered_only.items():
        slave.vars[next(vr for vr, v in slave.vars.items() if v.name == key[4:])].setter(value)
    assert run(50, 100) != first
    # and a state blob survives the restricted unpickler
    assert module.Integrator._fmu_state_from_bytes(module.Integrator._fmu_state_to_bytes(complete)).keys() \
        == complete.keys()


def test_state_blob_with_code_is_refused():
    import pickle

    from flexlambda.cosim.fmu.slave import StatefulSlave

    evil = pickle.dumps({"time": 0.0, "attr:x": print})
    assert StatefulSlave._fmu_state_from_bytes(evil) is None


def _global(module: str, name: str) -> bytes:
    return b"c" + module.encode() + b"\n" + name.encode() + b"\n"


# Blobs of a few dozen bytes that ask for a gigabyte each (pickle opcodes written by hand).
_GIGABYTE = b"J\x00\xca\x9a;"  # the int 10**9
HUGE_BLOBS = {
    "bytes(10**9)": b"\x80\x05" + _global("builtins", "bytes") + b"(" + _GIGABYTE + b"tR.",
    "an empty array of 10**9 elements": b"\x80\x05" + _global("numpy._core.multiarray", "_reconstruct")
    + _global("numpy", "ndarray") + _GIGABYTE + b"\x85C\x01b\x87R.",
    "a data type of 800 MB": b"\x80\x05" + _global("numpy", "dtype") + b"X\x02\x00\x00\x00f8"
    + b"J\x00\xe1\xf5\x05" + b"\x85\x86\x85R.",
    "an OrderedDict of 10**9 items": b"\x80\x05" + _global("collections", "OrderedDict")
    + _global("builtins", "range") + _GIGABYTE + b"\x85R\x85R.",
}


def test_a_small_state_blob_cannot_allocate_more_than_its_size():
    import pytest
    from flexlambda.cosim.fmu.slave import StatefulSlave, _StateUnpickler

    for what, blob in HUGE_BLOBS.items():
        assert len(blob) < 100, what
        with pytest.raises(Exception) as refused:
            _StateUnpickler(blob).load()
        assert "may not contain" in str(refused.value) or "asks for" in str(refused.value), what
        assert StatefulSlave._fmu_state_from_bytes(blob) is None, what
