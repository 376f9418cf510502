"""A whole sweep as one call: check everything, plan the runs, run what is not done, report.

Everything that can be refused is refused before a single run starts: the
syntax of the ranges, the parameter names (against the system's connectors
and parameter files), the scenario, the controllers, the FMUs, the output
folder, and — when there is anything left to run — the scheduler.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from ...cosim.errors import UserError
from .space import Space
from .runs import RunSpec, run_id
from .store import RunStore, write_table
from .system_info import SystemInfo, inspect_system

DEFAULT_ALGORITHM = "gauss-seidel"  # reproduces the sampled loop (a controller stepped before what it drives)
# A run that has not come back after this long hangs its worker (local workers only): generous, as the
# loop costs about 20 µs a step (a loaded machine, a first run loading the FMUs: far less than this).
HANG_BASE_S, HANG_PER_STEP_S = 60.0, 0.01


@dataclass
class SweepConfig:
    space: Space
    controllers: list[str | None]
    out: Path
    ssp: Path | None = None  # None: the project's system (built if its FMUs are missing)
    scenario: str | None = None
    step: float | None = None
    stop: float | None = None
    algorithm: str = DEFAULT_ALGORITHM
    scheduler: str | None = None
    workers: int | None = None
    command: str = ""  # the command line, for the summary
    run_timeout: float | None = None  # [s] local workers: a run not back by then hangs (None: from its steps)


@dataclass
class SweepOutcome:
    specs: list[RunSpec]
    rows: list[dict]  # in plan order; a run without a row (lost) is missing
    submitted: int
    reused: int
    lost: list[tuple[str, str]] = field(default_factory=list)
    table: Path | None = None
    summary: Path | None = None


def project_system() -> Path:
    """The project's own system, built from its sources on first use (project.default_system)."""
    from ..project import default_system

    return default_system()


def _known_controllers(info: SystemInfo) -> tuple[str, ...] | None:
    """The controller kinds of our own system (None for a system without our Controller component)."""
    if "controller" not in info.connectors.get("controller", {}):
        return None
    from ..control.controllers import KINDS
    return KINDS


def _positive(value: float | None, option: str) -> None:
    if value is not None and not (math.isfinite(value) and value > 0):
        raise UserError(f"{option} {value}: must be a positive finite number")


def plan(config: SweepConfig) -> tuple[SystemInfo, list[RunSpec]]:
    """Check the configuration against the system and list its runs (nothing runs here)."""
    from ...cosim.master.run import DEFAULT_STEP

    _positive(config.step, "--step")
    _positive(config.stop, "--stop")
    _positive(config.run_timeout, "--run-timeout")
    if config.run_timeout is not None and config.scheduler:
        raise UserError("--run-timeout belongs to the local workers; an existing cluster runs without it")
    if config.workers is not None:
        if config.scheduler:
            raise UserError("--workers sizes the embedded cluster; an existing cluster (--scheduler) has its own")
        if config.workers < 1:
            raise UserError(f"--workers {config.workers}: need at least one worker")
    if config.scheduler and "://" not in config.scheduler:
        raise UserError(f"--scheduler {config.scheduler}: expected an address like tcp://127.0.0.1:8786")
    ssp = Path(config.ssp) if config.ssp is not None else project_system()
    if not ssp.exists():
        raise UserError(f"--ssp {ssp}: no such SSP, SSD or folder")
    info = inspect_system(ssp, config.scenario)
    if info.missing_fmus:
        raise UserError(f"FMU not found for component {info.missing_fmus[0]}; run `flexlambda build` first")
    option = "--grid" if config.space.grid else "--sample"
    for name in config.space.names:
        info.check_parameter(name, option)
    controllers = list(dict.fromkeys(config.controllers)) or [None]
    known = _known_controllers(info)
    for controller in controllers:
        if controller is not None and known is not None and controller not in known:
            raise UserError(f"--controller {controller}: unknown controller (choose from {', '.join(known)})")
    if any(c is not None for c in controllers) and known is None:
        raise UserError("--controller: this system has no controller.controller parameter to select one")
    step = float(config.step) if config.step is not None else DEFAULT_STEP
    stop = config.stop if config.stop is not None else info.stop_time
    if stop is None:
        raise UserError(f"{ssp}: no stop time: give --stop")
    stop = float(stop)
    if step > stop:
        raise UserError(f"--step {step:g} is longer than the run (--stop {stop:g})")
    points = config.space.points({name: info.nominal_value(name) for name in config.space.names})
    specs = []
    for controller in controllers:
        for sample, point in enumerate(points):
            rid = run_id(digest=info.digest, scenario=config.scenario, controller=controller, params=point,
                         step=step, stop=stop, algorithm=config.algorithm)
            specs.append(RunSpec(run_id=rid, sample=sample, ssp=str(info.path), scenario=config.scenario,
                                 controller=controller, params=tuple(point.items()), step=step, stop=stop,
                                 algorithm=config.algorithm))
    unique = {spec.run_id: spec for spec in specs}
    return info, list(unique.values())


def hang_timeout(spec: RunSpec) -> float:
    """[s] after which a run of this length counts as hanging its worker."""
    return HANG_BASE_S + HANG_PER_STEP_S * spec.stop / spec.step


def run_sweep(config: SweepConfig, *, client=None, progress: bool = True, report: bool = True,
              on_row: Callable[[dict, object], None] | None = None) -> SweepOutcome:
    """Run the sweep: on ``client`` (a dask Client), on config.scheduler, or on local warm workers."""
    import os

    from .engine import dask_client, run_local, run_on

    info, specs = plan(config)
    store = RunStore(config.out)
    done = {spec.run_id: store.load(spec.run_id) for spec in specs}
    pending = [spec for spec in specs if done[spec.run_id] is None]
    reused = len(specs) - len(pending)
    if progress:
        print(f"flexlambda sweep: {len(specs)} runs, {reused} already done in {config.out}, "
              f"{len(pending)} to run", flush=True)
    collected = None
    if pending:
        if client is not None:
            store.create()
            collected = run_on(client, pending, store, progress=progress, on_row=on_row)
        elif config.scheduler:
            with dask_client(config.scheduler) as own:
                store.create()
                collected = run_on(own, pending, store, progress=progress, on_row=on_row)
        else:
            store.create()
            collected = run_local(config.workers or os.cpu_count() or 1, pending, store, progress=progress,
                                  timeout=config.run_timeout or hang_timeout(pending[0]), on_row=on_row)
        for row in collected.rows:
            done[row["run_id"]] = row
    store.create()
    rows = [done[spec.run_id] for spec in specs if done[spec.run_id] is not None]
    outcome = SweepOutcome(specs=specs, rows=rows, submitted=collected.submitted if collected else 0,
                           reused=reused, lost=collected.lost if collected else [])
    outcome.table = write_table(Path(config.out) / "runs.csv", rows, config.space.names)
    if report and rows:
        outcome.summary = _report(config, info, specs, rows)
    return outcome


def _report(config: SweepConfig, info: SystemInfo, specs: list[RunSpec], rows: list[dict]) -> Path:
    from .report import write_figures, write_summary

    out = Path(config.out)
    figures = write_figures(out / "figures", rows, config.space.names,
                            units={name: info.unit(name) for name in config.space.names})
    controllers = ", ".join(c or "(system default)" for c in dict.fromkeys(s.controller for s in specs))
    kind = "grid" if config.space.grid else f"Monte Carlo, {config.space.samples} samples, seed {config.space.seed}"
    title = f"Sweep: {controllers} in scenario {config.scenario or '(system default)'} ({kind})"
    parameters = [(name, info.nominal_value(name),
                   p.describe() + (f" (one draw for {', '.join(p.names)})" if len(p.names) > 1 else ""))
                  for p in config.space.parameters for name in p.names]
    return write_summary(out / "summary.md", rows, title=title, command=config.command or "(API call)",
                         system=f"{info.path.name} (sha256 {info.digest[:12]}), step {specs[0].step:g} s, "
                                f"stop {specs[0].stop:g} s, {specs[0].algorithm}",
                         parameters=parameters, specs_by_id={s.run_id: s for s in specs}, figures=figures,
                         show_ssp=config.ssp is not None)
