"""The fault catalogue of a run: whatever ends it (a signal, a crash or hang of an FMU, a full disk, a
second run on the same folder, a bug), it ends with one line, a documented exit status, the rows so far
on disk and a summary that says the run did not complete.

The runs are of the core's command line (``python -m flexlambda.cosim run``) on the C test FMUs: two
masses on a spring, one of them the FaultyMass FMU, which fails, segfaults, hangs, aborts or exits on
command (tests/data/c_fmus/FaultyMass). Each run is a child process, but for the refusals before a
run and the bug outside one, which the command line's main shows the same in this process.
"""
import json
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest
from cosim_ssd import two_masses
from in_process import call_main

from flexlambda.cosim.command_line import main

H = 1e-3


def _start(*args, env=None, **popen):
    return subprocess.Popen([sys.executable, "-m", "flexlambda.cosim", "run", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env={**os.environ, **(env or {})}, **popen)


def _finish(child, timeout=60):
    out, err = child.communicate(timeout=timeout)
    return child.returncode, out, err


def _rows(out: Path) -> np.ndarray:
    return np.loadtxt(out / "result.csv", delimiter=",", skiprows=1, ndmin=2)


def _summary(out: Path) -> dict:
    return json.loads((out / "summary.json").read_text())


def _wait_for_rows(out: Path, t: float, deadline: float = 60.0) -> None:
    """Until result.csv holds a row at time >= t (the run is under way)."""
    end = time.monotonic() + deadline
    while time.monotonic() < end:
        try:
            lines = (out / "result.csv").read_text().splitlines()
            if len(lines) > 1 and float(lines[-1].split(",")[0]) >= t:
                return
        except (OSError, ValueError, IndexError):
            pass
        time.sleep(0.02)
    raise AssertionError(f"no row at t >= {t} in {out}")


@pytest.fixture
def faulty(tmp_path, c_fmu):
    """The two-mass system with mass1 a FaultyMass (no fault unless asked with --param)."""
    return two_masses(tmp_path / "sys", c_fmu, mass_fmu=c_fmu("FaultyMass"), stop=1000.0)


def _one_line(err: str) -> str:
    lines = [line for line in err.strip().splitlines() if line.strip()]
    assert len(lines) == 1, err[-2000:]
    assert "Traceback" not in err
    return lines[0]


@pytest.mark.slow
def test_sigterm_at_random_moments_keeps_every_row(tmp_path, faulty):
    """8 runs, each sent SIGTERM at a random moment: exit 143, one line, every step on disk. The runs go in
    batches of four at once, each batch's signals at random moments in the same 0.8 s."""
    rng = random.Random(20261217)
    for batch in range(2):
        outs = [tmp_path / f"out{batch}-{n}" for n in range(4)]
        children = [_start("--ssp", str(faulty), "--step", str(H), "--stop", "1000", "--out", str(out))
                    for out in outs]
        for out in outs:
            _wait_for_rows(out, 0.0)
        started = time.monotonic()
        for moment, child in sorted(((rng.uniform(0.0, 0.8), child) for child in children), key=lambda m: m[0]):
            time.sleep(max(0.0, started + moment - time.monotonic()))
            child.send_signal(signal.SIGTERM)
        for out, child in zip(outs, children):
            status, _, err = _finish(child)
            assert status == 128 + signal.SIGTERM, err[-2000:]
            assert "interrupted (SIGTERM) after" in _one_line(err)
            summary, rows = _summary(out), _rows(out)
            assert summary["completed"] is False and "interrupted (SIGTERM)" in summary["error"]
            assert len(rows) == summary["steps"] + 1 == summary["rows"]  # every step taken is on disk
            assert np.allclose(np.diff(rows[:, 0]), H)
            assert "safe state" in summary["error"] or "safe_stop" in summary


@pytest.mark.parametrize("fault, status", [(2, -signal.SIGSEGV), (4, -signal.SIGABRT), (5, 3)],
                         ids=["segfault", "abort", "exit"])
def test_an_fmu_that_crashes_the_process_leaves_the_rows_up_to_the_last_tenth_of_a_second(tmp_path, faulty,
                                                                                           fault, status):
    out = tmp_path / "out"
    child = _start("--ssp", str(faulty), "--step", str(H), "--stop", "5", "--param", f"mass1.fault={fault}",
                   "--param", "mass1.fault_at=0.55", "--out", str(out))
    code, _, err = _finish(child)
    assert code == status, err[-2000:]
    rows = _rows(out)
    assert rows[-1, 0] >= 0.55 - 0.1 - 1e-9  # streamed: at most 0.1 s of simulated time lost
    assert np.allclose(np.diff(rows[:, 0]), H)  # complete rows, in order
    assert _summary(out)["completed"] is False  # the summary written at the start says so


@pytest.mark.slow
@pytest.mark.parametrize("native", ["1", "0"], ids=["compiled-loop", "python-loop"])
def test_an_fmu_hanging_in_its_step_is_ended_by_the_watchdog_after_a_stop_request(tmp_path, faulty, native):
    """The compiled loop holds the GIL while it steps, so there its watchdog is a C thread; the Python
    loop's is a Python thread. Both end the run with the same line and summary."""
    out = tmp_path / "out"
    child = _start("--ssp", str(faulty), "--step", str(H), "--stop", "5", "--param", "mass1.fault=3",
                   "--param", "mass1.fault_at=0.3", "--out", str(out), env={"FLEXLAMBDA_NATIVE_LOOP": native})
    _wait_for_rows(out, 0.2)
    time.sleep(0.3)  # it hangs at 0.3 s of simulated time
    asked = time.monotonic()
    child.send_signal(signal.SIGTERM)
    code, _, err = _finish(child, timeout=30)
    assert code == 128 + signal.SIGTERM
    assert time.monotonic() - asked < 3.0 + 5.0  # the watchdog's grace, plus slack for a loaded machine
    line = _one_line(err)
    assert "did not return from its step" in line and "--isolate" in line
    summary, rows = _summary(out), _rows(out)
    assert summary["completed"] is False and summary["status"] == "hung"
    assert "interrupted (SIGTERM)" in summary["error"] and "hangs" in summary["error"]
    assert rows[-1, 0] >= 0.3 - 0.1 - 1e-9


def test_an_fmu_error_mid_run_ends_with_the_safe_state_and_the_rows(tmp_path, faulty):
    out = tmp_path / "out"
    code, _, err = _finish(_start("--ssp", str(faulty), "--step", str(H), "--stop", "1", "--param",
                                  "mass1.fault=1", "--param", "mass1.fault_at=0.25", "--safe", "F=0",
                                  "--out", str(out)))
    assert code == 2
    assert "fault_at reached" in _one_line(err) or "doStep" in err
    summary, rows = _summary(out), _rows(out)
    assert summary["completed"] is False and summary["safe_stop"]["commanded"]
    assert len(rows) == summary["steps"] + 1 and abs(rows[-1, 0] - 0.25) < 2 * H


@pytest.mark.slow
def test_a_second_run_on_the_same_output_folder_is_refused(tmp_path, faulty):
    out = tmp_path / "out"
    first = _start("--ssp", str(faulty), "--step", str(H), "--stop", "1000", "--out", str(out))
    _wait_for_rows(out, 0.0)
    code, _, err = _finish(_start("--ssp", str(faulty), "--stop", "0.1", "--out", str(out)))
    assert code == 2 and "in use by another run" in _one_line(err)
    first.send_signal(signal.SIGINT)
    first_code, _, _ = _finish(first)
    assert first_code == 130
    summary, rows = _summary(out), _rows(out)  # the first run's files, whole and consistent
    assert len(rows) == summary["steps"] + 1 and summary["stop"] == 1000.0
    code, _, err = _finish(_start("--ssp", str(faulty), "--stop", "0.1", "--out", str(out)))
    assert code == 0, err  # free again once the first run has ended
    assert _summary(out)["completed"] is True and len(_rows(out)) == 101


@pytest.mark.slow
def test_concurrent_runs_in_pairs_on_the_same_folders(tmp_path, c_fmu):
    """Ten runs, two on each of five folders: one of each pair is refused, every file is whole."""
    ssd = two_masses(tmp_path / "sys", c_fmu, stop=0.5)
    children = [(n, _start("--ssp", str(ssd), "--out", str(tmp_path / f"out{n // 2}"))) for n in range(10)]
    results = [(n, *_finish(child)) for n, child in children]
    for pair in range(5):
        codes = sorted(code for n, code, _, err in results if n // 2 == pair)
        errors = [err for n, code, _, err in results if n // 2 == pair and code != 0]
        # both may succeed one after the other; never both at once, never a broken file
        assert codes in ([0, 0], [0, 2]), errors
        for err in errors:
            assert "in use by another run" in _one_line(err)
        out = tmp_path / f"out{pair}"
        summary, rows = _summary(out), _rows(out)
        assert summary["completed"] is True and len(rows) == summary["steps"] + 1 == 501


def test_an_output_folder_that_cannot_be_written_is_refused_before_the_run(tmp_path, faulty, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    done = call_main(capsys, main, "run", "--ssp", str(faulty), "--stop", "0.1", "--out", str(blocker / "out"))
    assert done.returncode == 2 and "cannot write results to" in _one_line(done.stderr)


def _file_size_limit(size: int):
    """In the child: files may grow to ``size`` bytes, then writes fail (EFBIG), as on a full disk."""
    import resource

    return lambda: resource.setrlimit(resource.RLIMIT_FSIZE, (size, size))


def test_a_disk_that_fills_up_mid_run_ends_it_with_one_line_and_a_summary_that_says_so(tmp_path, faulty):
    out = tmp_path / "out"
    code, _, err = _finish(_start("--ssp", str(faulty), "--step", str(H), "--stop", "10", "--safe", "F=0",
                                  "--out", str(out), preexec_fn=_file_size_limit(64_000)))
    assert code == 2 and "File too large" in _one_line(err)
    summary = _summary(out)
    assert summary["completed"] is False and "File too large" in summary["error"]
    assert summary["safe_stop"]["commanded"]
    rows = _rows(out)  # whole rows only: the file was cut back to its last whole chunk
    assert len(rows) == summary["rows"] > 100 and np.allclose(np.diff(rows[:, 0]), H)


def test_a_full_disk_at_the_start_refuses_the_run(tmp_path, faulty, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "result.csv").symlink_to("/dev/full")  # every write: ENOSPC
    done = call_main(capsys, main, "run", "--ssp", str(faulty), "--stop", "1", "--out", str(out))
    assert done.returncode == 2 and "No space left on device" in _one_line(done.stderr)
    assert not (out / "summary.json").exists()


def test_a_bug_in_the_run_is_one_line_pointing_to_a_log(tmp_path, faulty):
    """An exception nobody foresaw (here: a result profile that breaks) takes the failure path of any other."""
    out = tmp_path / "out"
    script = f"""
import sys
import tempfile
from flexlambda.cosim.master import recording, run_command

class Broken(recording.KeepAll):
    def columns(self, names, data):
        if len(data):
            raise ZeroDivisionError("a bug in a profile")
        return names, data

original = run_command.run_with
run_command.run = lambda args: original(args, profile=Broken())
from flexlambda.cosim.command_line import main
sys.exit(main(["run", "--ssp", {str(faulty)!r}, "--stop", "1", "--safe", "F=0", "--out", {str(out)!r}]))
"""
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60)
    assert done.returncode == 70, done.stderr[-2000:]
    line = _one_line(done.stderr)
    assert "internal error" in line and "ZeroDivisionError: a bug in a profile" in line
    log = Path(line.rsplit("details in ", 1)[1].split(";")[0])
    assert log.is_file() and "Traceback" in log.read_text() and "ZeroDivisionError" in log.read_text()
    summary = _summary(out)
    assert summary["completed"] is False and summary["safe_stop"]["commanded"]


def test_a_bug_outside_a_run_is_one_line_pointing_to_a_log(tmp_path, capsys, monkeypatch):
    from flexlambda.cosim.master import run_command

    def broken(args):
        raise KeyError("nobody foresaw this")

    monkeypatch.setattr(run_command, "run", broken)
    done = call_main(capsys, main, "run", "--ssp", "x", env={"FLEXLAMBDA_LOG_DIR": str(tmp_path)})
    assert done.returncode == 70
    line = _one_line(done.stderr)
    assert "internal error" in line and "KeyError" in line and str(tmp_path) in line
    assert any("nobody foresaw this" in log.read_text() for log in tmp_path.glob("error-*.log"))


@pytest.mark.slow
def test_a_run_longer_than_a_few_seconds_shows_progress_on_a_terminal(tmp_path, faulty):
    import pty

    leader, follower = pty.openpty()
    out = tmp_path / "out"
    child = subprocess.Popen([sys.executable, "-m", "flexlambda.cosim", "run", "--ssp", str(faulty), "--stop", "2.5",
                              "--realtime", "--out", str(out)], stdout=subprocess.PIPE, stderr=follower)
    os.close(follower)
    seen = b""
    end = time.monotonic() + 60
    while time.monotonic() < end:
        try:
            chunk = os.read(leader, 1024)
        except OSError:
            break
        if not chunk:
            break
        seen += chunk
    child.wait(timeout=60)
    os.close(leader)
    assert child.returncode == 0
    assert b"t = " in seen and b"of 2.5 s" in seen and b"%)" in seen  # shown after 2 s (Progress.AFTER)


@pytest.mark.slow
@pytest.mark.parametrize("fault", [2, 3], ids=["segfault", "hang"])
def test_an_isolated_fmu_that_crashes_or_hangs_is_a_component_failure(tmp_path, faulty, fault):
    """--isolate: the FMU in a child process; its crash (at once) or hang (after the step timeout) ends the
    run with one line, the safe state sent to the rest and every row kept; no child is left behind."""
    out = tmp_path / "out"
    started = time.monotonic()
    code, _, err = _finish(_start("--ssp", str(faulty), "--step", str(H), "--stop", "2", "--param",
                                  f"mass1.fault={fault}", "--param", "mass1.fault_at=0.3", "--isolate", "mass1",
                                  "--safe", "F=0", "--out", str(out),
                                  env={"FLEXLAMBDA_ISOLATE_STEP_TIMEOUT": "2"}), timeout=120)
    assert code == 2, err[-2000:]
    line = _one_line(err)
    assert line.split("error: ", 1)[1].startswith("mass1: ")
    assert ("lost" in line if fault == 2 else "no answer" in line), line
    assert "safe state sent to mass2 (F=0)" in line and "unreachable: mass1" in line
    summary, rows = _summary(out), _rows(out)
    assert summary["completed"] is False and set(summary["safe_stop"]["commanded"]) == {"mass2"}
    assert len(rows) == summary["steps"] + 1 and abs(rows[-1, 0] - 0.3) < 2 * H
    if fault == 3:
        assert time.monotonic() - started > 2.0  # it waited for the step timeout, no longer than the test's
    assert not list(Path(tempfile.gettempdir()).glob(f"flexlambda-isolate-*{os.getpid()}*"))


@pytest.mark.slow
def test_isolation_leaves_the_results_of_a_healthy_run_unchanged(tmp_path, faulty):
    ran = {}
    for isolate in ([], ["--isolate", "all"]):
        out = tmp_path / f"out{len(isolate)}"
        code, _, err = _finish(_start("--ssp", str(faulty), "--step", str(H), "--stop", "0.5", *isolate,
                                      "--out", str(out)))
        assert code == 0, err
        ran[bool(isolate)] = (out / "result.csv").read_bytes()
    assert ran[True] == ran[False]
