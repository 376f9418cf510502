"""The blob of the controller's ahead-computed data, and a C caller that has nothing but it.

The blob round-trips (write_blob / read_blob, and the kernel's reader finds
every section); a small C program compiled from the kernel's files, given
only the blob and the settings, gives the Python controller's u sequence
bit for bit, in both measurement modes.
"""
import ctypes
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from flexlambda.robot.control.blob import read_blob, write_blob
from flexlambda.robot.control.controller_block import ControllerBlock
from flexlambda.robot.control.controllers import KINDS, NlcMomentumObserver, build_controller, controller_blobs
from flexlambda.robot.model.block_structs import KIND_CODES
from flexlambda.robot.model import native
from flexlambda.robot.model.plant import Plant, equilibrium_state
from flexlambda.robot.model.sensors import SensorModel
from parameter_sets import controller_parameters

KERNEL = Path(native.__file__).resolve().parent / "kernel"
SOURCES = ("robot_kernel.c", "blob.c", "sensors.c", "loads.c", "estimator.c", "controller_block.c",
           "disturbance_filter.c", "tracking_law.c")

# the C caller: settings, blob and the inputs from files, u of every sample to stdout (hex floats: exact)
CALLER = r"""
#include <stdio.h>
#include <stdlib.h>
#include "robot_blocks.h"

static void *slurp(const char *path, size_t *size) {
    FILE *f = fopen(path, "rb");
    if (!f) { perror(path); exit(2); }
    fseek(f, 0, SEEK_END);
    *size = (size_t)ftell(f);
    fseek(f, 0, SEEK_SET);
    void *data = malloc(*size + 8);
    if (fread(data, 1, *size, f) != *size) exit(2);
    fclose(f);
    return data;
}

int main(int argc, char **argv) {
    size_t settings_size, blob_size, inputs_size;
    lr_controller_settings *s = slurp(argv[1], &settings_size);
    void *blob = slurp(argv[2], &blob_size);
    double *in = slurp(argv[3], &inputs_size);
    if (settings_size != sizeof *s) return 3;
    static lr_controller c;
    int err = lr_controller_init(&c, s, blob, blob_size);
    if (err) { fprintf(stderr, "%s\n", lr_error_text(err)); return 4; }
    const int nq = c.nq, row = 6 + 2 * nq;
    const long samples = (long)(inputs_size / sizeof(double)) / row;
    for (long k = 0; k < samples; ++k) {
        const double *y = in + k * row, *q = y + 6, *qd = q + nq;
        double u[2], d[2];
        err = lr_controller_sample(&c, k, k * c.h, NULL, y, q, qd, u, d);
        if (err) { fprintf(stderr, "%s\n", lr_error_text(err)); return 5; }
        printf("%a %a %a %a\n", u[0], u[1], d[0], d[1]);
    }
    return 0;
}
"""


@pytest.fixture(scope="module")
def params():
    return controller_parameters()


def test_the_blob_round_trips(params, model):
    ctrl = build_controller({**params, "controller": "nlc-mdob", "measurement": "sensors"}, model=model)
    sections = ctrl.blob_sections()
    back = read_blob(ctrl.block.blob)
    assert list(back) == list(sections)
    for name, value in sections.items():
        want = np.asarray(value, float)
        assert np.array_equal(back[name], want.reshape(back[name].shape)), name
    assert write_blob(back) == ctrl.block.blob
    lib = native.load()
    buffer = ctypes.create_string_buffer(ctrl.block.blob)
    assert lib.lr_blob_check(ctypes.addressof(buffer), len(ctrl.block.blob)) == 0
    assert lib.lr_blob_check(ctypes.addressof(buffer), 20) != 0  # truncated
    with pytest.raises(ValueError, match="not a controller blob"):
        read_blob(b"NOTABLOB" + ctrl.block.blob[8:])


def test_every_kind_has_a_blob_that_serves_both_measurements(params, model):
    blobs = controller_blobs(params, model=model)
    assert set(blobs) == set(KIND_CODES) and set(KIND_CODES) <= set(KINDS)
    for kind, blob in blobs.items():
        sections = read_blob(blob)
        assert {"est_gain", "est_c", "gauge_inv", "sample_rows"} <= set(sections)
        assert sections["meta"][0, 1] == KIND_CODES[kind]
        ideal = build_controller({**params, "controller": kind, "measurement": "ideal"}, model=model)
        ControllerBlock(ideal.block.settings, blob, model.nq)  # an ideal controller accepts the sensors blob


def test_the_kernel_refuses_a_blob_of_another_kind(params, model):
    ctrl = build_controller({**params, "controller": "nlc", "measurement": "ideal"}, model=model)
    other = build_controller({**params, "controller": "fl", "measurement": "ideal"}, model=model)
    with pytest.raises(native.KernelError, match="setting"):
        type(ctrl.block)(ctrl.block.settings, other.block.blob, model.nq)


def closed_loop_inputs(ctrl, params, model, samples):
    """The Python controller closing the loop on the plant and its sensors: (inputs rows, u and d_hat rows)."""
    plant = Plant(model, equilibrium_state(model, params["x_ee_start"], params["y_ee_start"]), 5e-4)
    sensors = SensorModel(params)
    rows, outputs = [], []
    for k in range(samples):
        t = k * ctrl.h
        y = sensors.read(t, plant.q, plant.qd)
        rows.append(np.concatenate([y, plant.q, plant.qd]))
        u = ctrl.sample(t, y, plant.q, plant.qd)
        outputs.append(np.concatenate([u, ctrl.d_hat]))
        plant.advance(ctrl.h, u + np.array([3.0, -2.0]))  # a disturbance the observers see
    return np.array(rows), np.array(outputs)


@pytest.fixture(scope="module")
def caller(tmp_path_factory):
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None or sys.platform == "win32":
        pytest.skip("no C compiler for the C caller")
    folder = tmp_path_factory.mktemp("c_caller")
    (folder / "caller.c").write_text(CALLER)
    exe = folder / "caller"
    subprocess.run([cc, "-std=c99", "-O2", "-I", str(KERNEL), str(folder / "caller.c"),
                    *(str(KERNEL / name) for name in SOURCES), "-lm", "-o", str(exe)], check=True)
    return exe


@pytest.mark.slow
@pytest.mark.parametrize("kind, measurement", [("ff", "ideal"), ("fl", "sensors"), ("nlc", "ideal"),
                                               ("nlc-dob", "sensors"), ("nlc-mdob", "ideal"),
                                               ("nlc-mdob", "sensors"), ("nlc-kf", "ideal"), ("nlc-kf", "sensors"),
                                               ("lq-kf", "sensors")])
def test_a_c_caller_with_only_the_blob_gives_the_python_u(params, model, caller, tmp_path, kind, measurement):
    ctrl = build_controller({**params, "controller": kind, "measurement": measurement}, model=model)
    inputs, outputs = closed_loop_inputs(ctrl, params, model, 300)
    (tmp_path / "settings").write_bytes(bytes(ctrl.block.settings))
    (tmp_path / "blob").write_bytes(ctrl.block.blob)
    (tmp_path / "inputs").write_bytes(inputs.astype("<f8").tobytes())
    done = subprocess.run([str(caller), *(str(tmp_path / name) for name in ("settings", "blob", "inputs"))],
                          capture_output=True, text=True, check=True)
    got = np.array([[float.fromhex(v) for v in line.split()] for line in done.stdout.splitlines()])
    assert got.shape == outputs.shape
    assert np.array_equal(got, outputs)
    assert np.abs(outputs[:, :2]).max() > 1.0  # the loop did drive the robot


class PythonMdob(NlcMomentumObserver):
    """nlc-mdob's sample composed in Python from the kernel's laws and the class's helpers: what a kind
    without a case in controller_block.c does. Its block runs its parent's kind."""

    kind = "nlc-mdob, in Python"

    def update(self, t, q, qd):
        k = int(round(t / self.h))
        observer = self.observer
        observer.update(q, qd, self.u if k > 0 else None)
        ref = self._buffers.load_reference(self._reference_address(t, k), self._path(t, k), self._load_address,
                                           observer.estimate_address)
        u1, u2 = self._buffers.nlc_law(q, qd, ref, self._gains_address, Q_address=observer.force_address)[:2]
        h1, h2 = self._hold(k)
        self.u = self.limit(u1 + h1, u2 + h2)
        self.d_hat = observer.estimate[:2]
        observer.commit(q, qd, self.u)
        return self.u


@pytest.mark.parametrize("off_sample", [0.0, 0.37])
def test_a_kind_in_python_on_the_helpers_gives_the_blocks_u(params, model, off_sample):
    """The helpers a Python-side kind composes (reference and path rows, hold, limit, load block) are
    the block's: nlc-mdob stated in Python gives the kernel block's u, d_hat and d_load bit for bit."""
    p = {**params, "controller": "nlc-mdob", "measurement": "ideal", "u_max": 60.0}
    block_side = build_controller(p, model=model)
    python_side = PythonMdob(model, block_side.traj, p, flexible=block_side.flexible)
    tab, per = block_side.table, int(round(block_side.h / block_side.table.dt))
    rng = np.random.default_rng(3)
    for k in range(200):
        t = (k + (off_sample if k % 5 == 2 else 0.0)) * block_side.h
        q = tab.q[k * per] + rng.normal(scale=1e-5, size=model.nq)
        qd = tab.qd[k * per] + rng.normal(scale=1e-3, size=model.nq)
        assert np.array_equal(python_side.update(t, q, qd), block_side.update(t, q, qd)), f"u at t = {t}"
        assert np.array_equal(python_side.d_hat, block_side.d_hat)
        assert np.array_equal(python_side.d_load, block_side.d_load)
    assert np.abs(block_side.u).max() == 60.0 or np.abs(block_side.d_load).max() > 0
