"""One co-simulation as a Python call: ``cosimulate(ssp, ...) -> Result``.

``flexlambda run`` is a thin layer over this; a parameter sweep calls it
directly. The function owns the whole life cycle: whatever happens, every FMU
instance is terminated and freed and an extracted .ssp removed before it
returns or raises.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from ..errors import UserError
from ..ssp import ParameterBinding, read_parameter_set, read_parameter_units, read_system
from .algorithms import LoopStatistics, Pacer, gauss_seidel_order, plan_steps, run_steps
from .compatibility import replacement_mismatches
from .recording import ColumnProfile, KeepAll, Recorder, write_results
from ..remote.protocol import is_remote_source
from .safe_stop import SafeState, read_safe_state, safe_stop
from .system import CosimulationError, Interrupted, build_system

DEFAULT_STEP = 1e-3
# What ``controller=C`` (``--controller C``) sets: a parameter applied before ``params``.
CONTROLLER_PARAMETER = "controller.controller"


def _project_system() -> Path:
    """The project's own system: the built archive if there is one, else the SSP sources in ssp/."""
    root = Path(__file__).resolve().parents[4]
    built = root / "build" / "LambdaRobot.ssp"
    return built if built.is_file() else root / "ssp"


# What ``--ssp`` defaults to; the robot study may point it elsewhere with set_default_system.
_default_system: Callable[[], Path] = _project_system


def default_system() -> Path:
    return _default_system()


def set_default_system(function: Callable[[], Path]) -> None:
    global _default_system
    _default_system = function


# Who knows a system better than the master: a factory (spec, params) -> (record, profile)
# or None picks the variables to record and how to present them for systems it recognizes.
_profile_factories: list[Callable] = []


def register_profile(factory: Callable) -> None:
    if factory not in _profile_factories:
        _profile_factories.append(factory)


def _recognized(spec, params) -> tuple[list[str] | None, ColumnProfile | None]:
    for factory in _profile_factories:
        found = factory(spec, params)
        if found is not None:
            return found
    return None, None


@dataclass
class Result:
    names: list[str]
    data: np.ndarray
    summary: dict
    out_dir: Path | None = None
    ignored_parameters: list[str] = field(default_factory=list)

    def column(self, name: str) -> np.ndarray:
        return self.data[:, self.names.index(name)]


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


def cosimulate(ssp: str | Path | None = None, *, scenario: str | None = None, controller: str | None = None,
               params: list[str] = (), step: float | None = None, stop: float | None = None,
               start: float | None = None, algorithm: str = "gauss-seidel", replace: dict | list = None,
               multiples: dict | list = None, out: str | Path | None = None, record: list[str] | None = None,
               profile: ColumnProfile | None = None, pacer: Pacer | None = None,
               tolerance: float = 1e-10, max_iterations: int = 20, summary_extra: dict | None = None,
               safe: list[str] | None = None) -> Result:
    """Run one co-simulation; with ``out`` write result.csv and summary.json there.

    On a failure after the start (an FMU error, a loop that does not converge,
    a lost remote component, Ctrl-C) the safe state (the SSD's annotation
    org.flexlambda.safe-state, plus ``safe`` NAME=VALUE pairs) is commanded to
    every component still reachable, the rows recorded so far are still
    written, and ``CosimulationError``
    (a UserError, one line) is raised with the partial Result in ``.partial``.
    """
    replace = _parse_pairs(replace, "--replace")
    try:
        extra_safe = SafeState.parse(safe or ())
    except ValueError as exc:
        raise UserError(f"--safe: {exc}") from None
    multiples = {k: _int(v, k) for k, v in _parse_pairs(multiples, "--multiple").items()}
    params = list(params)
    if controller:
        params.insert(0, f"{CONTROLLER_PARAMETER}={controller}")
    spec = read_system(ssp if ssp is not None else default_system())
    system = None
    recorder = None
    error = None
    stop_report = None
    stats = LoopStatistics()
    wall_start = time.perf_counter()
    try:
        if scenario:
            add_scenario(spec, scenario)
        if profile is None and record is None:
            record, profile = _recognized(spec, params)
        h = float(step) if step is not None else DEFAULT_STEP
        t0 = float(start) if start is not None else (spec.default_experiment.start_time or 0.0)
        t_end = stop if stop is not None else spec.default_experiment.stop_time
        if t_end is None:
            raise UserError(f"{spec.ssd_path}: no stop time: give --stop or a DefaultExperiment stopTime")
        t_end = float(t_end)
        for name, path in replace.items():
            if name not in spec.components:
                raise UserError(f"--replace {name}=...: no component {name!r} (components: "
                                f"{', '.join(spec.components)})")
            remote = is_remote_source(path)
            if not remote and not Path(path).is_file():
                raise UserError(f"--replace {name}={path}: no such file")
            problems = replacement_mismatches(spec.components[name], path, step=h * multiples.get(name, 1),
                                              needs_state=algorithm == "iterative")
            if problems:
                raise UserError(f"--replace {name}={path} does not fit component {name!r}: " + "; ".join(problems))
            spec.components[name].source = path if remote else str(Path(path).resolve())

        system = build_system(spec, params=params, record=record)
        steps = plan_steps(system, h, t0, t_end, multiples, algorithm)
        recorder = Recorder(system.output_names, steps + 1,
                            variables=record if record is not None else system.connected_outputs)
        order = gauss_seidel_order(system)
        system.instantiate()
        stats.init_iterations = system.initialize(t0, t_end, order)
        run_steps(system, algorithm=algorithm, step=h, start=t0, steps=steps, multiples=multiples,
                  observer=recorder, pacer=pacer, order=order if algorithm != "jacobi" else None,
                  tolerance=tolerance, max_iterations=max_iterations, stats=stats)
        error = None
    except CosimulationError as exc:
        error = exc
    except KeyboardInterrupt:
        # taken between steps (cosim/master/interrupts.py): a failure like any other, safe state included
        error = Interrupted(f"interrupted (Ctrl-C) after {stats.steps} steps")
    except UserError:
        raise
    except Exception as exc:  # a ComponentError during instantiation or initialization
        from .component import ComponentError
        if not isinstance(exc, ComponentError):
            raise
        error = CosimulationError(str(exc))
    finally:
        if system is not None:
            if error is not None:
                # Before anything is freed: command the safe state to what is still reachable.
                report = safe_stop(system.components,
                                   _safe_state(spec).merged(extra_safe))
                stop_report = report.as_dict()
                error = type(error)(f"{error}; {report.line()}")
            system.free()
        spec.close()

    wall = time.perf_counter() - wall_start
    profile = profile or KeepAll()
    names, data = (recorder.names, recorder.data) if recorder else (["time"], np.zeros((0, 1)))
    names, data = profile.columns(names, data)
    simulated = (data[-1, 0] - data[0, 0]) if len(data) else 0.0
    summary = {"ssp": str(ssp if ssp is not None else default_system()), "scenario": scenario,
               "controller": controller, "step": h, "stop": t_end, "algorithm": algorithm,
               "multiples": multiples, "replace": replace, "params": params, "steps": stats.steps,
               "wall_time_s": wall, "loop_wall_time_s": stats.wall_time_s,
               "real_time_factor": simulated / stats.wall_time_s if stats.wall_time_s > 0 else None,
               "init_iterations": stats.init_iterations, "loop": stats.loop,
               "timing": {n: t.as_dict() for n, t in stats.timing.items()}}
    if algorithm == "iterative":
        summary.update(iterations_total=stats.iterations_total, iterations_max=stats.iterations_max)
    if pacer is not None and hasattr(pacer, "summary"):
        summary["realtime"] = pacer.summary()
    if system is not None and system.ignored_parameters:
        summary["ignored_parameters"] = system.ignored_parameters
    summary.update(summary_extra or {})
    if len(data):
        summary.update(profile.metrics(names, data))
    if error is not None:
        summary["error"] = str(error)
        if stop_report is not None:
            summary["safe_stop"] = stop_report
    result = Result(names=names, data=data, summary=summary, out_dir=Path(out) if out else None,
                    ignored_parameters=system.ignored_parameters if system else [])
    if out is not None:
        write_results(out, names, data, summary)
    if error is not None:
        raise type(error)(str(error), partial=result)
    return result


def add_scenario(spec, scenario: str) -> None:
    """Put the scenario's parameter set last among the system-level bindings of ``spec``.

    Convention: scenario S is the system-level set scenario_S.ssv (or S.ssv) next to the SSD.
    """
    found = spec.find_resource(f"scenario_{scenario}.ssv") or spec.find_resource(f"{scenario}.ssv")
    if found is None:
        known = sorted(p.stem for p in spec.base_dir.rglob("*.ssv"))
        raise UserError(f"no scenario {scenario!r} next to {spec.ssd_path} "
                        f"(found: {', '.join(known) or 'none'})")
    spec.parameter_bindings.append(ParameterBinding(source=found, values=read_parameter_set(found)))
    for unit_name, unit in read_parameter_units(found).items():
        spec.units.setdefault(unit_name, unit)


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
