"""flexlambda sweep on warm workers: rows equal to runs done alone, worker loss, resume, seeds, faults, bad input.

The FMUs are built once into a temporary folder and every sweep gets that
archive with --ssp. Runs are short (--stop 0.1 to 0.3 s). Tests marked
``slow`` start worker processes (or a Dask cluster) and run several
co-simulations. The pool's own faults (a worker that dies, hangs or is
killed) are in test_pool.py.
"""
from __future__ import annotations

import json
import math
import os
import signal
import socket
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from pathlib import Path

import pytest

from flexlambda.cli import main
from flexlambda.robot.sweep import SweepConfig, run_sweep
from flexlambda.robot.sweep.space import make_space
from flexlambda.robot.sweep.store import read_table

VENV_BIN = Path(sys.executable).parent
METRICS = ("e_abs_max", "e_abs_rms", "strain_residual")
ENVIRONMENT_COLUMNS = ("wall_time_s", "cpu_time_s", "worker")  # how long and where a run took: not its result


@pytest.fixture(scope="module")
def system(robot_fmus) -> Path:
    return robot_fmus["ssp"]


def sweep_cli(capsys, *args) -> tuple[int, str, str]:
    capsys.readouterr()
    status = main(["sweep", "--no-progress", *args])
    out, err = capsys.readouterr()
    return status, out, err


def same_number(a: float, b: float) -> bool:
    """To the bit (both NaN counts as the same)."""
    return (math.isnan(a) and math.isnan(b)) or a == b


def solo_run(system: Path, row: dict, parameter_names: list[str], out: Path) -> dict:
    """The same run alone, with `flexlambda run` in a process of its own."""
    params = [arg for name in parameter_names for arg in ("--param", f"{name}={row[name]!r}")]
    subprocess.run([str(VENV_BIN / "flexlambda"), "run", "--ssp", str(system), "--scenario", "combined",
                    "--controller", row["controller"], "--stop", "0.3", *params, "--out", str(out)],
                   check=True, capture_output=True)
    return json.loads((out / "summary.json").read_text())


@pytest.mark.slow
def test_grid_rows_equal_the_same_runs_alone_then_a_rerun_computes_nothing(system, tmp_path, capsys):
    out = tmp_path / "grid"
    args = ["--ssp", str(system), "--scenario", "combined", "--controller", "nlc-dob,nlc-mdob",
            "--grid", "friction.Fc=4:12:2", "--grid", "plant.m_ee=-50%:50%:2", "--stop", "0.3",
            "--workers", "2", "--out", str(out)]
    status, stdout, _ = sweep_cli(capsys, *args)
    assert status == 0
    rows = read_table(out / "runs.csv")
    names = ["friction.Fc", "plant.m_ee"]
    assert len(rows) == 8 and all(row["status"] == "ok" for row in rows)
    assert len({row["worker"] for row in rows}) == 2  # each warm worker ran several, on its loaded FMUs
    points = sorted((row["friction.Fc"], round(row["plant.m_ee"], 12)) for row in rows)
    assert points == sorted(2 * [(4.0, 0.1), (4.0, 0.3), (12.0, 0.1), (12.0, 0.3)])  # m_ee nominal 0.2 kg
    # Alone: one run of each controller from each warm worker (the other rows take the same path with
    # other numbers); a run alone in a process of its own costs a start of the FMUs.
    last = {(row["worker"], row["controller"]): k for k, row in enumerate(rows)}
    assert {controller for _, controller in last} == {"nlc-dob", "nlc-mdob"}
    chosen = sorted(last.values())
    with ThreadPoolExecutor(2) as pool:
        solos = list(pool.map(lambda k: solo_run(system, rows[k], names, tmp_path / f"solo{k}"), chosen))
    for row, solo in zip([rows[k] for k in chosen], solos):
        for metric in METRICS:
            assert same_number(row[metric], solo[metric]), (row, metric, solo[metric])
        assert row["steps"] == solo["steps"] == 300

    # The same command again: nothing runs, the table is the same.
    table = (out / "runs.csv").read_text()
    config = config_for(system, out, grid=["friction.Fc=4:12:2", "plant.m_ee=-50%:50%:2"],
                        controllers=["nlc-dob", "nlc-mdob"], stop=0.3)
    outcome = run_sweep(config, progress=False)
    assert outcome.submitted == 0 and outcome.reused == 8
    assert (out / "runs.csv").read_text() == table
    status, stdout, _ = sweep_cli(capsys, *args)
    assert status == 0 and "(0 run now, 8 reused, 0 failed)" in stdout

    # An interrupted sweep (two rows missing) resumes with exactly those two.
    missing = [rows[1]["run_id"], rows[6]["run_id"]]
    for run_id in missing:
        (out / "runs" / f"{run_id}.json").unlink()
    ran = []
    outcome = run_sweep(config, progress=False, on_row=lambda row, pool: ran.append(row["run_id"]))
    assert outcome.submitted == 2 and sorted(ran) == sorted(missing)
    assert drop_environment(read_table(out / "runs.csv")) == drop_environment(rows)


def config_for(system: Path, out: Path, *, controllers=("nlc-dob",), grid=(), sample=(), samples=None, seed=None,
               stop=0.1) -> SweepConfig:
    return SweepConfig(space=make_space(list(grid), list(sample), samples, seed), controllers=list(controllers),
                       out=out, ssp=system, scenario="combined", stop=stop)


def drop_environment(rows: list[dict]) -> list[dict]:
    return [{k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in row.items()
             if k not in ENVIRONMENT_COLUMNS} for row in rows]


@pytest.mark.slow
def test_a_worker_killed_mid_sweep_has_its_run_retried_and_the_sweep_completes(system, tmp_path):
    killed = []

    def kill_a_busy_worker(row, pool):
        if not killed and pool.busy_pids():  # after the first row: a worker with a run in hand
            killed.append(pool.busy_pids()[0])
            os.kill(killed[0], signal.SIGKILL)

    config = config_for(system, tmp_path / "killed", sample=["friction.Fc=uniform%:50"], samples=6, seed=3)
    config.workers = 2
    outcome = run_sweep(config, progress=False, report=False, on_row=kill_a_busy_worker)
    assert killed and not outcome.lost and outcome.submitted == 6
    rows = read_table(tmp_path / "killed" / "runs.csv")
    assert len(rows) == 6 and all(row["status"] == "ok" for row in rows), [row["reason"] for row in rows]
    assert sorted(row["sample"] for row in rows) == list(range(6))  # none lost, none twice
    assert len({row["run_id"] for row in rows}) == 6 == len(list((tmp_path / "killed" / "runs").glob("*.json")))
    assert (tmp_path / "killed" / "runs.csv").read_text().count("\n") == 7  # the header and six rows


@pytest.mark.slow
def test_the_same_seed_gives_the_identical_table(system, tmp_path):
    sample = ["friction.Fc=uniform%:50", "load.A_step=normal:1:0.2"]
    tables = []
    for name in ("first", "second"):
        run_sweep(config_for(system, tmp_path / name, sample=sample, samples=3, seed=11), progress=False,
                  report=False)
        tables.append(read_table(tmp_path / name / "runs.csv"))
    assert len(tables[0]) == 3 and all(row["status"] == "ok" for row in tables[0])
    assert drop_environment(tables[0]) == drop_environment(tables[1])


def test_draws_follow_the_seed_and_stay_in_their_ranges():
    space = make_space(sample=["friction.Fc=uniform%:50", "friction.Fs=uniform:10:14"], samples=200, seed=5)
    nominal = {"friction.Fc": 8.0, "friction.Fs": None}
    points = space.points(nominal)
    assert points == space.points(nominal)
    assert points != make_space(sample=space_texts(space), samples=200, seed=6).points(nominal)
    fc = [p["friction.Fc"] for p in points]
    fs = [p["friction.Fs"] for p in points]
    assert 4.0 <= min(fc) < 4.5 and 11.5 < max(fc) <= 12.0
    assert 10.0 <= min(fs) and max(fs) <= 14.0
    together = make_space(sample=["friction.Fc,friction.Fs=uniform%:50"], samples=50, seed=5)
    drawn = together.points({"friction.Fc": 8.0, "friction.Fs": 12.0})
    assert all(abs(p["friction.Fs"] / p["friction.Fc"] - 1.5) < 1e-12 for p in drawn)  # one draw scales both
    assert min(p["friction.Fc"] for p in drawn) < 6 and max(p["friction.Fc"] for p in drawn) > 10
    grid = make_space(grid=["friction.Fc=-50%:50%:3", "load.A_step=0:2:2"]).points({"friction.Fc": 8.0})
    assert grid == [{"friction.Fc": a, "load.A_step": b} for a in (4.0, 8.0, 12.0) for b in (0.0, 2.0)]


def space_texts(space) -> list[str]:
    return [p.text for p in space.parameters]


@pytest.mark.slow
def test_a_failing_run_is_recorded_with_its_reason_and_the_sweep_goes_on(system, tmp_path):
    # vs = 0 makes the Stribeck curve undefined: the friction FMU discards its first step. One worker:
    # the good run after the failed one runs on FMUs instantiated anew.
    config = config_for(system, tmp_path / "faults", grid=["friction.vs=0:0.01:2"])
    config.workers = 1
    outcome = run_sweep(config, progress=False)
    rows = {row["friction.vs"]: row for row in read_table(tmp_path / "faults" / "runs.csv")}
    assert rows[0.01]["status"] == "ok" and rows[0.01]["reason"] == ""
    assert rows[0.0]["status"] == "failed" and "friction" in rows[0.0]["reason"]
    assert "\n" not in rows[0.0]["reason"] and math.isnan(rows[0.0]["e_abs_max"])
    summary = (tmp_path / "faults" / "summary.md").read_text()
    assert "1 failed" in summary and rows[0.0]["reason"] in summary
    assert not outcome.lost


def nobody_listens(port: int) -> bool:
    with socket.socket() as probe:
        return probe.connect_ex(("127.0.0.1", port)) != 0


def group_gone(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return True
    return False


def end_group(process: subprocess.Popen) -> None:
    """SIGTERM the process group (a clean Dask shutdown), SIGKILL what is left after 20 s."""
    os.killpg(process.pid, signal.SIGTERM)
    try:
        process.wait(timeout=20)
    except subprocess.TimeoutExpired:
        pass
    deadline = time.monotonic() + 20
    while not group_gone(process.pid) and time.monotonic() < deadline:
        time.sleep(0.1)
    if not group_gone(process.pid):
        os.killpg(process.pid, signal.SIGKILL)
        process.wait()


@contextmanager
def dask_cluster_by_hand(folder: Path):
    """`dask scheduler` and `dask worker` as a user starts them, on loopback, no dashboard; ended on exit."""
    scheduler_file = folder / "scheduler.json"
    common = dict(stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    processes = [subprocess.Popen([str(VENV_BIN / "dask"), "scheduler", "--host", "127.0.0.1", "--port", "0",
                                   "--no-dashboard", "--dashboard-address", "127.0.0.1:0", "--scheduler-file", str(scheduler_file)], **common)]
    try:
        deadline = time.monotonic() + 60
        while not scheduler_file.is_file() and time.monotonic() < deadline:
            time.sleep(0.1)
        address = json.loads(scheduler_file.read_text())["address"]
        processes.append(subprocess.Popen([str(VENV_BIN / "dask"), "worker", address, "--host", "127.0.0.1",
                                           "--nworkers", "1", "--nthreads", "1", "--no-dashboard"], **common))
        yield address, [process.pid for process in processes]
    finally:
        for process in reversed(processes):
            end_group(process)


@pytest.mark.slow
def test_a_sweep_runs_on_a_cluster_started_with_dask_commands(system, tmp_path, capsys):
    from dask.distributed import Client

    with dask_cluster_by_hand(tmp_path) as (address, groups):
        assert address.startswith("tcp://127.0.0.1:")
        with Client(address, timeout="60s") as c:  # wait until the worker has joined
            c.wait_for_workers(1, timeout=60)
        status, stdout, err = sweep_cli(capsys, "--ssp", str(system), "--scenario", "combined",
                                        "--controller", "nlc-mdob", "--grid", "load.A_step=0.5:1.5:2",
                                        "--stop", "0.1", "--scheduler", address, "--out", str(tmp_path / "remote"))
        assert status == 0, err
        rows = read_table(tmp_path / "remote" / "runs.csv")
        assert [row["status"] for row in rows] == ["ok", "ok"]
        assert len({row["worker"] for row in rows}) == 1  # the one worker of that cluster
    port = int(address.rsplit(":", 1)[1])
    assert nobody_listens(port) and all(group_gone(pgid) for pgid in groups)


@pytest.mark.parametrize("args, reason", [
    (["--grid", "friction.Fx=1:2:2"], "component 'friction' has no parameter 'Fx'"),
    (["--grid", "frictoin.Fc=1:2:2"], "no component 'frictoin'"),
    (["--grid", "friction.Fc=1:2:0"], "empty range (N=0"),
    (["--grid", "friction.Fc=3:2:4"], "empty range (LO 3 > HI 2)"),
    (["--sample", "friction.Fc=uniform:3:2", "--samples", "4"], "empty range (LO 3 >= HI 2)"),
    (["--sample", "friction.Fc=uniform%:0", "--samples", "4"], "empty range (P=0"),
    (["--sample", "friction.Fc=triangle:1:2", "--samples", "4"], "unknown distribution 'triangle'"),
    (["--sample", "friction.Fc=uniform%:50", "--samples", "0"], "empty sample"),
    (["--sample", "friction.Fc=uniform%:50"], "--sample needs --samples N"),
    (["--sample", "friction.Fc,friction.Fs=uniform:1:2", "--samples", "4"], "share one relative draw"),
    (["--grid", "friction.enabled=0:1:2"], "varies Real parameters"),
    (["--grid", "plant.x_ee=0:1:2"], "is an output of 'plant'"),
    (["--grid", "friction.Fc=4:12:2", "--controller", "pid"], "--controller pid: unknown controller"),
    (["--grid", "friction.Fc=4:12:2", "--scenario", "storm"], "--scenario storm: no such scenario"),
    (["--grid", "friction.Fc=4:12:1000", "--grid", "friction.Fs=10:14:1000", "--grid", "load.A_step=0:2:1000"],
     "1000000000 is more than the limit of 1000000 runs"),
    (["--sample", "friction.Fc=uniform%:50", "--samples", "1000000000000"], "FLEXLAMBDA_MAX_RUNS"),
])
def test_bad_input_is_one_line_and_nothing_runs(system, tmp_path, capsys, args, reason):
    base = {"--scenario": "combined", "--controller": "nlc-dob"}
    given = dict(zip(args[::2], args[1::2]))
    extra = [item for key, value in base.items() if key not in given for item in (key, value)]
    status, _, err = sweep_cli(capsys, "--ssp", str(system), *extra, *args, "--out", str(tmp_path / "bad"))
    assert status == 2
    assert err.count("\n") == 1 and reason in err, err
    assert not (tmp_path / "bad").exists()


def test_an_unreachable_scheduler_is_refused_before_any_run(system, tmp_path, capsys):
    with socket.socket() as holder:  # a loopback port nobody listens on
        holder.bind(("127.0.0.1", 0))
        port = holder.getsockname()[1]
    status, _, err = sweep_cli(capsys, "--ssp", str(system), "--scenario", "combined", "--controller", "nlc-dob",
                               "--grid", "friction.Fc=4:12:2", "--scheduler", f"tcp://127.0.0.1:{port}",
                               "--out", str(tmp_path / "unreachable"))
    assert status == 2 and err.count("\n") == 1 and "cannot connect" in err, err
    assert not (tmp_path / "unreachable").exists()


@pytest.mark.slow
def test_a_run_stopped_by_ctrl_c_is_no_result(system, tmp_path):
    """SIGINT to a worker mid-run: the run is not stored (the next sweep reruns it), the sweep ends."""
    from flexlambda.robot.sweep.engine import run_local
    from flexlambda.robot.sweep.runs import RunSpec
    from flexlambda.robot.sweep.store import RunStore

    specs = [RunSpec(run_id=name, sample=k, ssp=str(system), scenario="combined", controller="nlc-dob", params=(),
                     step=step, stop=stop, algorithm="gauss-seidel")
             for k, (name, step, stop) in enumerate([("short0", 1e-3, 0.05), ("short1", 1e-3, 0.05),
                                                     ("long", 1e-4, 60.0)])]
    store = RunStore(tmp_path / "interrupted")
    store.create()
    sent = []

    def interrupt_the_long_run(row, pool):
        if len(list(store.folder.glob("*.json"))) == 2:  # both short runs done: the long one is in the
            time.sleep(1.0)  # other (warm) worker's step loop by now
            for pid in pool.busy_pids():
                os.kill(pid, signal.SIGINT)
                sent.append(pid)
    collected = run_local(2, specs, store, progress=False, timeout=60, on_row=interrupt_the_long_run)
    assert len(sent) == 1 and sorted(row["run_id"] for row in collected.rows) == ["short0", "short1"]
    assert collected.lost == [("long", "interrupted (Ctrl-C)")]
    assert store.load("long") is None and store.load("short0")["status"] == "ok"
