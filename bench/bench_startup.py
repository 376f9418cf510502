"""One `flexlambda run` as a user sees it: the whole process's wall time, and the share of each phase.

    python bench/bench_startup.py [--ssp BUILT.ssp] [--repeat 10] [--keep DIR]

Without --ssp the four FMUs and the archive are built first with
``flexlambda build --out DIR`` (a temporary folder, or --keep), so the
figures are those of the current sources. The command timed is

    flexlambda run --scenario combined --controller nlc-dob --ssp BUILT.ssp --out OUT

Whole process: the median of --repeat runs of the installed ``flexlambda``
console script, from the spawn to the exit as the parent sees it (target:
at most 0.3 s). Phases: the same command, --repeat times more, run by a small
driver (``python -c``) that calls ``flexlambda.cli.main`` and times, by
wrapping the functions that do them as their modules load:

- start: spawn to the driver's first line (the interpreter and its site);
- imports: the command's own imports (the command line's, the master's,
  fmpy's); an import made inside one of the phases below (an FMU importing its
  library, numpy, scipy at instantiation) is that phase's;
- unpack: getting the .ssp's files (in ``read_system``: its copy kept in the cache
  checked, or the archive unpacked) and each FMU's (``ExtractionCache.acquire``: likewise);
- instantiate: loading each FMU's binary and fmi2Instantiate;
- init: setup, the start values and parameters, initialization mode;
- loop: the steps (``run_steps``);
- write: the end of the run (``report``): the last rows to result.csv, the
  metrics (read back from it), summary.json; the rows written while the loop
  runs are the loop's;
- other: the rest of the command (the project's system and its key, reading
  the model descriptions, building the system graph, freeing the FMUs);
- exit: from the command's return to the process's end (``flexlambda.cli.end_process``:
  the atexit handlers, and for ``run`` no interpreter teardown).

The driver starts and ends the process as the console script does
(``flexlambda.cli.start_process`` and ``end_process``).

Each phase is its median over the runs (so the phases need not add up to the
median whole), as wall time and as CPU time (user + system; on a shared
machine the CPU time moves less with the others' load than the wall time).
The driver's wrapping costs a few ms; the whole-process figures come from the
plain command. Plain and driven runs alternate. The children run without
PYTHONDONTWRITEBYTECODE (as in a user's shell), so the package's own modules
are read from their byte code as a user's are, not compiled anew every run.
"""
from __future__ import annotations

import argparse
import io
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

PHASES = ("start", "imports", "unpack", "instantiate", "init", "loop", "write", "other", "exit")
TARGET_S = 0.3

# The driver: argv[1] is the JSON file for its timings, the rest is the command line.
DRIVER = r'''
import time
T0, C0 = time.perf_counter(), time.process_time()
import builtins, importlib, importlib.abc, importlib.machinery, json, sys

spent = {}  # phase -> [wall, cpu] spent in it, nested timed calls excluded
stack = []  # [phase, wall at entry, cpu at entry, nested wall, nested cpu]


def enter(phase):
    stack.append([phase, time.perf_counter(), time.process_time(), 0.0, 0.0])


def leave():
    phase, wall0, cpu0, nested_wall, nested_cpu = stack.pop()
    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    total = spent.setdefault(phase, [0.0, 0.0])
    total[0] += wall - nested_wall
    total[1] += cpu - nested_cpu
    if stack:
        stack[-1][3] += wall
        stack[-1][4] += cpu


def timed(function, phase):
    def wrapper(*args, **kwargs):
        # Only the command's own imports are "imports": one made inside a timed phase
        # (an FMU importing its library at instantiation, a lazy import) is that phase's.
        if phase == "imports" and stack and stack[-1][0] != "command":
            return function(*args, **kwargs)
        enter(phase)
        try:
            return function(*args, **kwargs)
        finally:
            leave()
    wrapper.__wrapped__ = function
    return wrapper


def patch(owner, name, phase):
    if owner is not None and callable(getattr(owner, name, None)):
        setattr(owner, name, timed(getattr(owner, name), phase))


PATCHES = {  # module -> what to time in it, once it has loaded
    "flexlambda.cosim.master.run": lambda m: [patch(m, "read_system", "unpack"),
                                             patch(m, "run_steps", "loop"), patch(m, "report", "write")],
    "flexlambda.cosim.master.fmu_component": lambda m: [
        patch(getattr(m, "LocalFMU", None), "instantiate", "instantiate"),
        patch(getattr(m, "ExtractionCache", None), "acquire", "unpack")],
    "flexlambda.cosim.master.system": lambda m: patch(getattr(m, "System", None), "initialize", "init"),
}


class AfterLoad(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path, target=None):
        if name not in PATCHES:
            return None
        spec = importlib.machinery.PathFinder.find_spec(name, path)
        if spec is not None and spec.loader is not None:
            execute = spec.loader.exec_module

            def exec_module(module):
                execute(module)
                PATCHES[name](module)
            spec.loader.exec_module = exec_module
        return spec


sys.meta_path.insert(0, AfterLoad())
builtins.__import__ = timed(builtins.__import__, "imports")
importlib.import_module = timed(importlib.import_module, "imports")
out, sys.argv = sys.argv[1], ["flexlambda", *sys.argv[2:]]
enter("command")
import flexlambda.cli as cli
getattr(cli, "start_process", lambda: None)()  # as the console script starts (an older checkout: nothing)
status = cli.main()
leave()
T1, C1 = time.perf_counter(), time.process_time()
with open(out, "w") as f:
    json.dump({"t0": T0, "c0": C0, "t1": T1, "c1": C1, "spent": spent, "status": status}, f)
getattr(cli, "end_process", sys.exit)(status)  # as the console script ends (an older checkout: sys.exit)
'''


def flexlambda_script() -> str:
    script = Path(sys.executable).with_name("flexlambda")
    if not script.is_file():
        raise SystemExit(f"{script}: no flexlambda console script next to this Python (pip install -e .)")
    return str(script)


def build(out: Path) -> Path:
    subprocess.run([flexlambda_script(), "build", "--out", str(out)], check=True, stdout=subprocess.DEVNULL,
                   env=CHILD_ENV)
    return out / "LambdaRobot.ssp"


def command(ssp: Path, out: Path) -> list[str]:
    return ["run", "--scenario", "combined", "--controller", "nlc-dob", "--ssp", str(ssp), "--out", str(out)]


def fmu_files(ssp: Path) -> dict[str, int]:
    """FMU in the archive -> how many files it holds (what each run unpacks)."""
    counts = {}
    with zipfile.ZipFile(ssp) as archive:
        for name in archive.namelist():
            if name.endswith(".fmu"):
                with archive.open(name) as member, zipfile.ZipFile(io.BytesIO(member.read())) as fmu:
                    counts[Path(name).stem] = sum(1 for info in fmu.infolist() if not info.is_dir())
    return counts


# A user's environment: byte code written once and read by every later run.
CHILD_ENV = {name: value for name, value in os.environ.items() if name != "PYTHONDONTWRITEBYTECODE"}


def timed_process(argv: list[str]) -> tuple[float, float]:
    """(wall, CPU: user + system) of one child process, spawn to exit."""
    start = time.perf_counter()
    child = subprocess.Popen(argv, stdout=subprocess.DEVNULL, env=CHILD_ENV)
    _, status, usage = os.wait4(child.pid, 0)
    wall = time.perf_counter() - start
    child.returncode = os.waitstatus_to_exitcode(status)
    if child.returncode != 0:
        raise SystemExit(f"{' '.join(argv[:2])} ... failed with exit status {child.returncode}")
    return wall, usage.ru_utime + usage.ru_stime


def machine_floor(repeat: int = 5) -> tuple[float, float, float]:
    """Median wall of a bare interpreter, of one that imports numpy and of one that imports numpy and
    fmpy: what this machine charges any run with Python FMUs on the fmpy master before flexlambda does
    anything (where one run took 0.29 s, numpy's import was 55-100 ms of it; docs/cosim.md, Performance)."""
    walls = [[timed_process([sys.executable, "-c", code])[0] for _ in range(repeat)]
             for code in ("pass", "import numpy", "import numpy, fmpy")]
    return tuple(statistics.median(w) for w in walls)


def whole_process(ssp: Path, out: Path) -> tuple[float, float]:
    return timed_process([flexlambda_script(), *command(ssp, out)])


def phases(ssp: Path, out: Path, scratch: Path) -> dict[str, tuple[float, float]]:
    """phase -> (wall, CPU) of one driven run."""
    timings = scratch / "phases.json"
    spawn = time.perf_counter()
    wall, cpu = timed_process([sys.executable, "-c", DRIVER, str(timings), *command(ssp, out)])
    data = json.loads(timings.read_text())
    spent = {phase: tuple(values) for phase, values in data["spent"].items()}
    return {"start": (data["t0"] - spawn, data["c0"]), "exit": (spawn + wall - data["t1"], cpu - data["c1"]),
            "other": spent.pop("command", (0.0, 0.0)), **spent, "whole": (wall, cpu)}


def _ms(values) -> str:
    return f"{statistics.median(values) * 1e3:.0f}"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ssp", help="a built LambdaRobot.ssp (default: build one first)")
    parser.add_argument("--repeat", type=int, default=10)
    parser.add_argument("--keep", help="build into this folder and keep it (and the last run's output)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="bench_startup_") as tmp:
        scratch = Path(tmp)
        ssp = Path(args.ssp) if args.ssp else build(Path(args.keep) if args.keep else scratch / "build")
        out = scratch / "run"
        whole_process(ssp, out)  # warm-up: the OS's file caches
        wholes, runs = [], []
        for _ in range(args.repeat):  # alternating: a burst of other load hits both alike
            wholes.append(whole_process(ssp, out))
            runs.append(phases(ssp, out, scratch))
        if args.keep:
            shutil.copytree(out, Path(args.keep) / "run", dirs_exist_ok=True)
        files = fmu_files(ssp)  # before the scratch build goes
        bare, numpy, fmpy = machine_floor()
    walls, cpus = [w for w, _ in wholes], [c for _, c in wholes]
    print(f"{ssp}: " + ", ".join(f"{name} {count} files" for name, count in files.items()))
    whole = statistics.median(walls)
    print(f"flexlambda run --scenario combined --controller nlc-dob (0.9 s closed loop, 900 steps); "
          f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f}")
    print(f"whole process: wall {_ms(walls)} ms (median of {args.repeat}; min {min(walls) * 1e3:.0f}, "
          f"max {max(walls) * 1e3:.0f}), CPU {_ms(cpus)} ms; target <= {TARGET_S * 1e3:.0f} ms wall: "
          f"{'met' if whole <= TARGET_S else 'not met'}")
    print(f"this machine's floor: a bare interpreter {bare * 1e3:.0f} ms, one that imports numpy "
          f"{numpy * 1e3:.0f} ms, numpy and fmpy {fmpy * 1e3:.0f} ms (wall, medians of 5)")
    driven = [statistics.median(r["whole"][i] for r in runs) for i in (0, 1)]
    print(f"by phase (medians of {args.repeat} driven runs, whole {driven[0] * 1e3:.0f} ms wall, "
          f"{driven[1] * 1e3:.0f} ms CPU):")
    print(f"  {'phase':12s} {'wall ms':>8s} {'share':>6s} {'CPU ms':>8s} {'share':>6s}")
    for phase in PHASES:
        wall, cpu = (statistics.median(r.get(phase, (0.0, 0.0))[i] for r in runs) for i in (0, 1))
        print(f"  {phase:12s} {wall * 1e3:8.1f} {100 * wall / driven[0]:5.1f}% {cpu * 1e3:8.1f} "
              f"{100 * cpu / driven[1]:5.1f}%")
    return 0


if __name__ == "__main__":
    sys.exit(main())
