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

import signal
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import UserError
from ..remote.protocol import is_remote_source
from ..ssp import SystemStructure, read_system
from ..ssp.parameters import add_scenario
from .algorithms import (CouplingAlgorithm, LoopStatistics, Pacer, coupling, gauss_seidel_order, plan_steps,
                         run_steps)
from .compatibility import replacement_mismatches
from .component import ComponentError
from .recording import ColumnProfile, KeepAll, Recorder, write_results
from .safe_stop import SafeState, read_safe_state, safe_stop
from .system import CosimulationError, Interrupted, System, build_system

DEFAULT_STEP = 1e-3


@dataclass
class Result:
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
            pacer: Pacer | None = None, safe: list[str] | None = None) -> Prepared:
    """Everything before the first FMU call: UserError (one line) for what does not fit."""
    started = time.perf_counter()
    algorithm = coupling(algorithm) if isinstance(algorithm, str) else algorithm
    replace = _parse_pairs(replace, "--replace")
    try:
        extra_safe = SafeState.parse(safe or ())
    except ValueError as exc:
        raise UserError(f"--safe: {exc}") from None
    multiples = {k: _int(v, k) for k, v in _parse_pairs(multiples, "--multiple").items()}
    params = list(params)
    profile = profile or KeepAll()
    spec = read_system(ssp)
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
        system = build_system(spec, params=params, record=record)
        steps = plan_steps(system, h, t0, t_end, multiples, algorithm)
        recorder = Recorder(system.output_names, steps + 1,
                            variables=record if record is not None else system.connected_outputs)
    except BaseException as exc:
        if system is not None:
            system.free()
        spec.close()
        if isinstance(exc, ComponentError):  # a component that cannot be loaded or reached
            raise CosimulationError(str(exc)) from None
        raise
    return Prepared(ssp=str(ssp), spec=spec, system=system, algorithm=algorithm, step=h, start=t0, stop=t_end,
                    steps=steps, multiples=multiples, replace=replace, params=params, scenario=scenario,
                    recorder=recorder, profile=profile, pacer=pacer,
                    safe=_safe_state(spec).merged(extra_safe), started=started)


def _replace(spec: SystemStructure, name: str, path: str, *, step: float, needs_state: bool) -> None:
    """Swap component ``name`` for the FMU (or remote://) ``path`` after checking that it fits."""
    if name not in spec.components:
        raise UserError(f"--replace {name}=...: no component {name!r} (components: "
                        f"{', '.join(spec.components)})")
    remote = is_remote_source(path)
    if not remote and not Path(path).is_file():
        raise UserError(f"--replace {name}={path}: no such file")
    problems = replacement_mismatches(spec.components[name], path, step=step, needs_state=needs_state)
    if problems:
        raise UserError(f"--replace {name}={path} does not fit component {name!r}: " + "; ".join(problems))
    spec.components[name].source = path if remote else str(Path(path).resolve())


def execute(prepared: Prepared) -> Execution:
    """Initialize and step the system; frees it (and the extracted .ssp) whatever happens.

    A failure after the start (an FMU error, a loop that does not converge, a lost
    remote component, Ctrl-C) commands the safe state (the SSD's annotation
    org.flexlambda.safe-state, plus the ``safe`` pairs) to every component still
    reachable and is returned, not raised; a UserError of the set-up is raised.
    """
    system, algorithm = prepared.system, prepared.algorithm
    stats = LoopStatistics()
    error = report = None
    try:
        system.instantiate()
        # initialization settles the inputs in signal-flow order, whatever the coupling
        stats.init_iterations = system.initialize(prepared.start, prepared.stop, gauss_seidel_order(system))
        run_steps(system, algorithm=algorithm, step=prepared.step, start=prepared.start, steps=prepared.steps,
                  multiples=prepared.multiples, observer=prepared.recorder, pacer=prepared.pacer, stats=stats)
    except CosimulationError as exc:
        error = exc
    except KeyboardInterrupt as exc:
        # taken between steps (cosim/master/interrupts.py): a failure like any other, safe state included
        signum = getattr(exc, "signum", signal.SIGINT)
        error = Interrupted(f"interrupted ({getattr(exc, 'what', 'Ctrl-C')}) after {stats.steps} steps",
                            signum=signum)
    except UserError:
        raise
    except ComponentError as exc:  # during instantiation or initialization
        error = CosimulationError(str(exc))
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


def report(prepared: Prepared, execution: Execution, out: str | Path | None = None,
           summary_extra: dict | None = None) -> Result:
    """The Result (and with ``out`` result.csv and summary.json there) of an executed run.

    A failed run raises its ``CosimulationError`` (a UserError, one line) with the
    partial Result, the rows recorded up to the failure, in ``.partial``.
    """
    stats, error, profile = execution.stats, execution.error, prepared.profile
    names, data = profile.columns(prepared.recorder.names, prepared.recorder.data)
    simulated = (data[-1, 0] - data[0, 0]) if len(data) else 0.0
    summary = {"ssp": prepared.ssp, "scenario": prepared.scenario, "step": prepared.step, "stop": prepared.stop,
               "algorithm": prepared.algorithm.name, "multiples": prepared.multiples, "replace": prepared.replace,
               "params": prepared.params, "steps": stats.steps, "wall_time_s": execution.wall_time_s,
               "loop_wall_time_s": stats.wall_time_s,
               "real_time_factor": simulated / stats.wall_time_s if stats.wall_time_s > 0 else None,
               "init_iterations": stats.init_iterations, "loop": stats.loop,
               "timing": {n: t.as_dict() for n, t in stats.timing.items()}}
    summary.update(prepared.algorithm.summary(stats))
    if prepared.pacer is not None and hasattr(prepared.pacer, "summary"):
        summary["realtime"] = prepared.pacer.summary()
    ignored = prepared.system.ignored_parameters
    if ignored:
        summary["ignored_parameters"] = ignored
    summary.update(summary_extra or {})
    if len(data):
        summary.update(profile.metrics(names, data, prepared.system.parameters))
    if error is not None:
        summary["error"] = str(error)
        if execution.safe_stop is not None:
            summary["safe_stop"] = execution.safe_stop
    result = Result(names=names, data=data, summary=summary)
    if out is not None:
        write_results(out, names, data, summary)
    if error is not None:
        raise error.amended(partial=result)
    return result


def cosimulate(ssp: str | Path, *, out: str | Path | None = None, summary_extra: dict | None = None,
               **options) -> Result:
    """Run one co-simulation of ``ssp`` (options: those of ``prepare``); with ``out`` write
    result.csv and summary.json there. A failed run raises as ``report`` says."""
    prepared = prepare(ssp, **options)
    return report(prepared, execute(prepared), out, summary_extra)


def _safe_state(spec) -> SafeState:
    """The SSD's safe-state annotation (none for a system without an SSD file)."""
    if spec.ssd_path is None:
        return SafeState()
    try:
        return read_safe_state(spec.ssd_path)
    except (OSError, ValueError):
        return SafeState()


def _int(value, name: str) -> int:
    try:
        return int(value)
    except (TypeError, ValueError):
        raise UserError(f"--multiple {name}={value}: the multiple must be a whole number") from None
