"""One co-simulation as a Python call: ``cosimulate(ssp, ...) -> Result``.

``flexlambda run`` is a thin layer over this; a parameter sweep calls it
directly. It is three steps, each usable alone: ``prepare`` reads the system,
applies its scenario and parameters, checks replacements, loads the
components and plans the steps; ``execute`` runs it (a failure commands the
safe state to what is still reachable); ``report`` shapes the recorded rows
through the result profile, writes the files and raises for a failed run.
Whatever happens, every FMU instance is terminated and freed and an extracted
.ssp removed before ``execute`` returns (or ``prepare`` raises).
"""
from __future__ import annotations

import json
import signal
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from ..errors import UserError, write_bug_log
from ..ssp import SystemStructure, read_system
from ..ssp.parameters import add_scenario
from .algorithms import (CouplingAlgorithm, LoopStatistics, Pacer, coupling, gauss_seidel_order, plan_steps,
                         run_steps)
from .compatibility import replacement_mismatches
from .component import ComponentError
from .fmu_component import EXTRACTIONS
from .output import RESULT_NAME, SUMMARY_NAME, OutputDir, ResultFile, write_summary
from .recording import ColumnProfile, KeepAll, Recorder
from .safe_stop import SafeState, read_safe_state, safe_stop
from .system import CosimulationError, Interrupted, System, build_system

DEFAULT_STEP = 1e-3
FLUSH_SIMULATED = 0.1  # [s] of simulated time at most between two hand-ons of the rows to disk
FLUSH_WALL = 1.0  # [s] of wall time likewise
HANG_GRACE = 3.0  # [s] a stop request may wait for the step in progress before the watchdog ends the run


class InternalError(CosimulationError):
    """A bug of ours (or an exception nobody foresaw) during a run: one line, the details in a log file."""

    exit_status = 70  # EX_SOFTWARE


@dataclass
class Result:
    """A finished run: the recorded columns and the summary."""

    names: list[str]
    data: np.ndarray
    summary: dict

    def column(self, name: str) -> np.ndarray:
        return self.data[:, self.names.index(name)]


@dataclass
class Prepared:
    """A system ready to run: read, parameterized, its components loaded, its steps planned."""

    ssp: str
    spec: SystemStructure
    system: System
    algorithm: CouplingAlgorithm
    step: float
    start: float
    stop: float
    steps: int
    multiples: dict[str, int]
    replace: dict[str, str]
    params: list[str]
    scenario: str | None
    recorder: Recorder
    profile: ColumnProfile
    pacer: Pacer | None
    safe: SafeState
    started: float  # perf_counter() when preparing began
    output: OutputDir | None = None  # the claimed --out folder, streamed into while the run goes
    keep: bool = True  # the rows also in memory, for the Result
    summary_extra: dict = field(default_factory=dict)


@dataclass
class Execution:
    """How a prepared run went: its statistics, and the failure that ended it early (if any)."""

    stats: LoopStatistics
    wall_time_s: float
    error: CosimulationError | None = None
    safe_stop: dict | None = None


def _parse_pairs(items, option: str) -> dict[str, str]:
    if isinstance(items, dict):
        return dict(items)
    pairs = {}
    for text in items or ():
        name, sep, value = text.partition("=")
        if not sep or not name or not value:
            raise UserError(f"{option} {text!r}: expected COMPONENT=VALUE")
        pairs[name.strip()] = value.strip()
    return pairs


def prepare(ssp: str | Path, *, scenario: str | None = None, params=(), step: float | None = None,
            stop: float | None = None, start: float | None = None,
            algorithm: str | CouplingAlgorithm = "gauss-seidel", replace: dict | list = None,
            multiples: dict | list = None, record: list[str] | None = None, profile: ColumnProfile | None = None,
            pacer: Pacer | None = None, safe: list[str] | None = None, out: str | Path | None = None,
            keep: bool = True, progress: Callable[[float, float], None] | None = None,
            summary_extra: dict | None = None, isolate=(), warm=None) -> Prepared:
    """Everything before the first FMU call: UserError (one line) for what does not fit.

    With ``out`` the folder is claimed first (created, proven writable, locked
    against a second run), and ``result.csv`` is written while the run goes;
    ``keep=False`` keeps no rows in memory (the Result then has none).
    ``progress(t, stop)`` is called whenever rows reach the disk. The components
    named in ``isolate`` (``all``: every FMU of the system) run in child
    processes of their own (remote/isolation.py). With ``warm`` (a
    warm.WarmSystem) the system and its loaded FMUs come from there.
    """
    started = time.perf_counter()
    output = OutputDir.claim(out) if out is not None else None
    try:
        return _prepare(ssp, started, output, scenario=scenario, params=params, step=step, stop=stop,
                        start=start, algorithm=algorithm, replace=replace, multiples=multiples, record=record,
                        profile=profile, pacer=pacer, safe=safe, keep=keep, progress=progress,
                        summary_extra=summary_extra, isolate=list(isolate or ()), warm=warm)
    except BaseException:
        if output is not None:
            output.release()
        raise


def _prepare(ssp, started, output, *, scenario, params, step, stop, start, algorithm, replace, multiples, record,
             profile, pacer, safe, keep, progress, summary_extra, isolate, warm) -> Prepared:
    algorithm = coupling(algorithm) if isinstance(algorithm, str) else algorithm
    replace = _parse_pairs(replace, "--replace")
    try:
        extra_safe = SafeState.parse(safe or ())
    except ValueError as exc:
        raise UserError(f"--safe: {exc}") from None
    multiples = {k: _int(v, k) for k, v in _parse_pairs(multiples, "--multiple").items()}
    params = list(params)
    profile = profile or KeepAll()
    spec = warm.spec() if warm is not None else read_system(ssp, kept_copy=EXTRACTIONS.kept_copy)
    system = None
    try:
        if scenario:
            add_scenario(spec, scenario)
        if record is None:
            record = profile.record(spec)
        h = float(step) if step is not None else DEFAULT_STEP
        t0 = float(start) if start is not None else (spec.default_experiment.start_time or 0.0)
        t_end = stop if stop is not None else spec.default_experiment.stop_time
        if t_end is None:
            raise UserError(f"{spec.ssd_path}: no stop time: give --stop or a DefaultExperiment stopTime")
        t_end = float(t_end)
        for name, path in replace.items():
            _replace(spec, name, path, step=h * multiples.get(name, 1), needs_state=algorithm.needs_state)
        system = build_system(spec, params=params, record=record,
                              factory=warm.factory if warm is not None else _factory(spec, isolate))
        steps = plan_steps(system, h, t0, t_end, multiples, algorithm)
        capacity = min(steps + 1, max(1, int(FLUSH_SIMULATED / h + 1e-9)))
        recorder = Recorder(system.output_names, record if record is not None else system.connected_outputs,
                            capacity=capacity, profile=profile, keep=keep or output is None, wall_flush=FLUSH_WALL,
                            on_flush=(lambda t: progress(t, t_end)) if progress is not None else None,
                            expected_rows=steps + 1)
        if output is not None:
            recorder.sink = ResultFile(output.path / RESULT_NAME, recorder.written_names)
    except BaseException as exc:
        if system is not None:
            system.free()
        spec.close()
        if isinstance(exc, ComponentError):  # a component that cannot be loaded or reached
            raise CosimulationError(str(exc)) from None
        raise
    prepared = Prepared(ssp=str(ssp), spec=spec, system=system, algorithm=algorithm, step=h, start=t0,
                        stop=t_end,
                    steps=steps, multiples=multiples, replace=replace, params=params, scenario=scenario,
                    recorder=recorder, profile=profile, pacer=pacer,
                    safe=_safe_state(spec).merged(extra_safe), started=started, output=output,
                    keep=keep or output is None, summary_extra=dict(summary_extra or {}))
    if output is not None:  # until the run ends, the folder says that it has not
        write_summary(output.path, {**_summary_head(prepared), "completed": False, "status": "running"},
                      durable=False)
    return prepared


def _factory(spec: SystemStructure, isolate: list[str]):
    """The components' factory: the isolated ones in child processes, the rest as the SSD says."""
    from .system import make_component

    if not isolate:
        return make_component
    names = [n for n in spec.components if not spec.components[n].is_remote] if "all" in isolate else isolate
    for name in names:
        if name not in spec.components:
            raise UserError(f"--isolate {name}: no component {name!r} (components: {', '.join(spec.components)})")
        if spec.components[name].is_remote:
            raise UserError(f"--isolate {name}: the component is remote already (it runs in another process)")
    chosen = set(names)

    def factory(cspec):
        if cspec.name not in chosen:
            return make_component(cspec)
        from ..remote.isolation import IsolatedFMU

        if not Path(cspec.source).is_file():
            raise UserError(f"component {cspec.name!r}: FMU not found: {cspec.source}")
        return IsolatedFMU(cspec.name, cspec.source)
    return factory


def _replace(spec: SystemStructure, name: str, path: str, *, step: float, needs_state: bool) -> None:
    """Swap component ``name`` for the FMU (or remote://) ``path`` after checking that it fits."""
    if name not in spec.components:
        raise UserError(f"--replace {name}=...: no component {name!r} (components: "
                        f"{', '.join(spec.components)})")
    from ..remote.protocol import is_remote_source  # here: the remote protocol (sockets) only for --replace

    remote = is_remote_source(path)
    if not remote and not Path(path).is_file():
        raise UserError(f"--replace {name}={path}: no such file")
    problems = replacement_mismatches(spec.components[name], path, step=step, needs_state=needs_state)
    if problems:
        raise UserError(f"--replace {name}={path} does not fit component {name!r}: " + "; ".join(problems))
    spec.components[name].source = path if remote else str(Path(path).resolve())


def execute(prepared: Prepared) -> Execution:
    """Initialize and step the system; frees it (and the extracted .ssp) whatever happens.

    Every failure after the start ends the same way and is returned, not
    raised: an FMU error, a loop that does not converge, a lost remote
    component, a stop request (Ctrl-C, SIGTERM, SIGHUP), a bad value from a
    peer, a bug of ours. The safe state (the SSD's annotation
    org.flexlambda.safe-state, plus the ``safe`` pairs) is commanded to every
    component still reachable, and the rows so far are kept. A component that
    hangs in a step, so that a stop request is never taken, is handled by the
    watchdog of ``interrupts``: rows and summary on disk, one line, exit.
    """
    system, algorithm = prepared.system, prepared.algorithm
    stats = LoopStatistics()
    error = report = None
    try:
        system.instantiate()
        # initialization settles the inputs in signal-flow order, whatever the coupling
        stats.init_iterations = system.initialize(prepared.start, prepared.stop, gauss_seidel_order(system))
        run_steps(system, algorithm=algorithm, step=prepared.step, start=prepared.start, steps=prepared.steps,
                  multiples=prepared.multiples, observer=prepared.recorder, pacer=prepared.pacer, stats=stats,
                  on_hang=lambda request: _last_words(prepared, request), hang_grace=HANG_GRACE,
                  last_words=_prepared_last_words(prepared))
    except CosimulationError as exc:
        error = exc
    except KeyboardInterrupt as exc:
        # taken between steps (cosim/master/interrupts.py): a failure like any other, safe state included
        signum = getattr(exc, "signum", signal.SIGINT)
        error = Interrupted(f"interrupted ({getattr(exc, 'what', 'Ctrl-C')}) after {stats.steps} steps",
                            signum=signum)
    except Exception as exc:
        error = _failure(prepared, exc, f"after {stats.steps} steps")
    finally:
        if error is not None:
            # Before anything is freed: command the safe state to what is still reachable.
            stopped = safe_stop(system.components, prepared.safe)
            report = stopped.as_dict()
            error = error.amended(f"{error}; {stopped.line()}")
        system.free()
        prepared.spec.close()
    return Execution(stats=stats, wall_time_s=time.perf_counter() - prepared.started, error=error,
                     safe_stop=report)


def _failure(prepared: Prepared, exc: Exception, when: str) -> CosimulationError:
    """Any exception of a run as its failure: a component's (during instantiation or initialization)
    or a value nobody foresaw (a UserError, e.g. from a peer) as it says; anything else is a bug of
    ours: one line, the traceback in a log."""
    if isinstance(exc, (ComponentError, UserError)):
        return CosimulationError(str(exc))
    return InternalError(f"internal error {when}: {_one_line(exc)}; details in {_bug_log(prepared, exc)}")


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def _bug_log(prepared: Prepared, exc: BaseException) -> str:
    return write_bug_log(exc, "run", str(prepared.output.path) if prepared.output is not None else None)


NO_SAFE_STATE_HERE = "no safe state could be commanded to components in this process (run them with --isolate)"


def _last_words(prepared: Prepared, request) -> None:
    """A stop request the loop never took: a component hangs inside a step. Called by the watchdog
    thread just before it ends the process: the rows so far and the summary to disk, the safe state
    to components in other processes (one hanging here cannot be called safely), one line."""
    remote = {name: c for name, c in prepared.system.components.items() if hasattr(c, "reachable")}
    if remote:
        safe = safe_stop(remote, prepared.safe).line()
    else:
        safe = NO_SAFE_STATE_HERE
    line = _hang_line(prepared, request.what, safe)
    try:
        prepared.recorder.flush()
        if prepared.output is not None:
            summary = {**_summary_head(prepared), "completed": False, "status": "hung",
                       "rows": prepared.recorder.sink.rows, "error": line.split(": error: ", 1)[1]}
            write_summary(prepared.output.path, summary)
    except Exception:  # the line matters more than the files now
        pass
    print(line, file=sys.stderr, flush=True)


def _hang_line(prepared: Prepared, what: str, safe: str) -> str:
    line = (f"interrupted ({what}), but a component did not return from its step within {HANG_GRACE:g} s "
            f"(it hangs); {safe}")
    if prepared.output is not None:
        line += f"; rows so far in {prepared.output.path / RESULT_NAME}"
    return f"{Path(sys.argv[0]).name or 'run'}: error: {line}"


def _prepared_last_words(prepared: Prepared):
    """The compiled loop's watchdog cannot run Python: its line and summary are written now, ``%s`` for the
    signal's name. Its components are all in this process, so no safe state can be sent."""
    from .interrupts import LastWords

    def formatted(text: str) -> str:  # a C format with one %s, for the signal's name
        return text.replace("%", "%%").replace("@SIGNAL@", "%s")

    line = _hang_line(prepared, "@SIGNAL@", NO_SAFE_STATE_HERE)
    if prepared.output is None:
        return LastWords(line=formatted(line))
    summary = {**_summary_head(prepared), "completed": False, "status": "hung",
               "error": line.split(": error: ", 1)[1]}
    text = json.dumps(summary, indent=2, default=str) + "\n"
    return LastWords(line=formatted(line), summary_path=str(prepared.output.path / SUMMARY_NAME),
                     summary=formatted(text))


def _summary_head(prepared: Prepared) -> dict:
    """The summary entries known before the run starts."""
    return {"ssp": prepared.ssp, "scenario": prepared.scenario, "step": prepared.step, "stop": prepared.stop,
            "algorithm": prepared.algorithm.name, "multiples": prepared.multiples, "replace": prepared.replace,
            "params": prepared.params, **prepared.summary_extra}


def report(prepared: Prepared, execution: Execution) -> Result:
    """The Result (and in the claimed output folder the final summary.json) of an executed run.

    The summary says whether the run completed. A failed run raises its
    ``CosimulationError`` (a UserError, one line) with the partial Result, the
    rows recorded up to the failure, in ``.partial``.
    """
    stats, error, profile, recorder = execution.stats, execution.error, prepared.profile, prepared.recorder
    try:
        recorder.flush()
    except Exception as exc:  # the disk filled up, the folder went away, the profile broke
        error = error or _failure(prepared, exc, "writing the last rows")
    if recorder.sink is not None:
        recorder.sink.close()
    if prepared.keep:
        names, data = profile.columns(recorder.names, recorder.data)
    else:  # the metrics' columns only, from the file: the run's length costs no memory
        names, data = _read_back(prepared, recorder.written_names)
    simulated = recorder.last_time - recorder.first_time if recorder.rows else 0.0
    summary = {**_summary_head(prepared), "steps": stats.steps,
               "rows": recorder.sink.rows if recorder.sink is not None else recorder.rows,  # on disk
               "wall_time_s": execution.wall_time_s, "loop_wall_time_s": stats.wall_time_s,
               "real_time_factor": simulated / stats.wall_time_s if stats.wall_time_s > 0 else None,
               "init_iterations": stats.init_iterations, "loop": stats.loop,
               "timing": {n: t.as_dict() for n, t in stats.timing.items()}}
    summary.update(prepared.algorithm.summary(stats))
    if prepared.pacer is not None and hasattr(prepared.pacer, "summary"):
        summary["realtime"] = prepared.pacer.summary()
    ignored = prepared.system.ignored_parameters
    if ignored:
        summary["ignored_parameters"] = ignored
    if len(data):
        summary.update(profile.metrics(names, data, prepared.system.parameters))
    summary["completed"] = error is None
    if error is not None:
        summary["error"] = str(error)
        if execution.safe_stop is not None:
            summary["safe_stop"] = execution.safe_stop
    result = (Result(names=names, data=data, summary=summary) if prepared.keep else
              Result(names=recorder.written_names, data=np.zeros((0, len(recorder.written_names))), summary=summary))
    try:
        if prepared.output is not None:
            write_summary(prepared.output.path, summary)
    except UserError as exc:
        error = error or CosimulationError(str(exc))
    finally:
        if prepared.output is not None:
            prepared.output.release()
    if error is not None:
        raise error.amended(partial=result)
    return result


def _read_back(prepared: Prepared, names: list[str]) -> tuple[list[str], np.ndarray]:
    """(names, data) of the columns the profile's metrics read, from the streamed result.csv (a run that
    kept no rows in memory)."""
    wanted = [c for c in getattr(prepared.profile, "metric_columns", None) or () if c in names]
    if not wanted or prepared.recorder.sink is None or prepared.recorder.sink.rows == 0:
        return wanted, np.zeros((0, len(wanted)))
    data = np.loadtxt(prepared.output.path / RESULT_NAME, delimiter=",", skiprows=1,
                      usecols=[names.index(c) for c in wanted], ndmin=2)
    return wanted, data


def cosimulate(ssp: str | Path, **options) -> Result:
    """Run one co-simulation of ``ssp`` (options: those of ``prepare``); with ``out`` write
    result.csv (while the run goes) and summary.json there. A failed run raises as ``report`` says."""
    prepared = prepare(ssp, **options)
    return report(prepared, execute(prepared))


def _safe_state(spec) -> SafeState:
    """The SSD's safe-state annotation (none for a system without an SSD file)."""
    if spec.ssd_path is None:
        return SafeState()
    try:
        return read_safe_state(spec.ssd_path)
    except (OSError, ValueError, UserError):
        return SafeState()


def _int(value, name: str) -> int:
    try:
        return int(value)
    except (TypeError, ValueError):
        raise UserError(f"--multiple {name}={value}: the multiple must be a whole number") from None
