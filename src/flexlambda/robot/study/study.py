"""Running the paper's grid: every scenario x controller, as the monolithic
reference and as a co-simulation of the FMUs, with the deviation between both.

One run (``run_task``) is the unit of work: it writes its reference (and
co-simulation) into ``OUT/runs/SCENARIO/CONTROLLER/{reference,cosim}`` and
returns the columns the figures and the table need. The grid runs with
``measurement = ideal`` (the controllers read the plant's exact state, as in
the paper: the claims and figures are decided on these); with both
measurement modes (the default) the same grid runs again on the sensors
(``measurement = sensors``: encoders and strain gauges through the state
estimator, docs/control.md), into ``OUT/runs/sensors/SCENARIO/CONTROLLER``. Runs go to the
sweep's warm worker processes (sweep/pool.py), one run at a time each because
the Python FMUs of a process share its interpreter; a worker keeps the
system's FMUs loaded from one co-simulation to the next (cosim/master/warm.py).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ... import blas_environment
from ...cosim.errors import UserError
from ..model.robot import RobotModel
from .analysis import add_rigid_ee
from .estimates import write_disturbance
from .reference import run_reference
from ...cosim.master.output import as_table, write_results
from .system import SCENARIOS, component_parameters

CONTROLLERS = ("fl", "nlc", "nlc-dob", "nlc-mdob", "nlc-kf", "lq-kf")

# result.csv column -> the co-simulation's COMPONENT.VARIABLE (docs/interfaces.md §6); e_abs is derived.
# The initial-error runs of the Lyapunov check: the plant starts this far (in x) from the
# desired start, with no disturbance, the case where eq. (6)/(16) promise a non-increasing V.
LYAPUNOV_OFFSET = 1e-3
LYAPUNOV_CONTROLLERS = ("nlc", "nlc-dob")
DECOUPLED_CONTROLLERS = ("nlc", "nlc-dob", "nlc-mdob")  # the claims' laws on K_P, K_D (fl has its own gains)
MEASUREMENTS = ("ideal", "sensors")
SENSORS = ("controller.measurement=sensors",)


@dataclass(frozen=True)
class Task:
    scenario: str
    controller: str
    out: Path                      # this run's folder: OUT/runs/SCENARIO/CONTROLLER
    ssp: Path | None = None        # the co-simulated system; None: reference only
    step: float = 1e-3
    stop: float = 0.9
    overrides: tuple[str, ...] = ()
    kind: str = "grid"             # "grid", "sensors" (the grid on the sensors), "lyapunov" (the initial-error
    #                                check), "decoupled" / "decoupled-lyapunov" (both with the decoupled gains)


@dataclass
class Outcome:
    task: Task
    reference: dict                # summary.json of the reference
    ref_columns: dict
    cosim: dict | None = None      # summary.json of the co-simulation
    cosim_columns: dict | None = None
    cosim_error: str | None = None
    deviation: float | None = None  # max ||x_ee,cosim - x_ee,ref|| [m]
    motion: dict = field(default_factory=dict)  # t_m, T of the trajectory
    disturbance: dict | None = None  # the reference's true disturbance and estimates (study/estimates.py)

    @property
    def columns(self) -> dict:
        """The run the figures show: the co-simulation when there is one, else the reference."""
        return self.cosim_columns if self.cosim_columns is not None else self.ref_columns


def ee_deviation(cosim: dict, reference: dict) -> float:
    """Max EE distance between two runs recorded on the same time grid [m]."""
    n = min(len(cosim["time"]), len(reference["time"]))
    if n == 0 or not np.allclose(cosim["time"][:n], reference["time"][:n], atol=1e-9):
        raise UserError("co-simulation and reference were not recorded on the same time grid")
    return float(np.max(np.hypot(cosim["x_ee"][:n] - reference["x_ee"][:n],
                                 cosim["y_ee"][:n] - reference["y_ee"][:n])))


def run_task(task: Task) -> Outcome:
    """The reference, then (with ``task.ssp``) the co-simulation of one scenario x controller."""
    params = component_parameters(task.scenario, task.controller, task.overrides)
    ctrl = params["controller"]
    motion = {"t_m": float(ctrl["t_m"]), "T": float(ctrl["T"])}
    ref = run_reference(params, step=task.step, stop=task.stop, scenario=task.scenario, estimates=True)
    ref.columns = add_rigid_ee(ref.columns, RobotModel(params["plant"]))
    write_results(task.out / "reference", *as_table(ref.columns), ref.summary)
    write_disturbance(task.out / "reference", ref.disturbance)  # beside result.csv, which stays as it was
    outcome = Outcome(task, ref.summary, ref.columns, motion=motion, disturbance=ref.disturbance)
    if task.ssp is None:
        return outcome

    from ...cosim.master.system import CosimulationError
    from .cosim_profile import robot_cosimulate

    try:
        # Gauss-Seidel in the SSD's order steps the sampled controller before the plant:
        # the sampled loop of the reference, without Jacobi's one-step delay.
        result = robot_cosimulate(task.ssp, controller=task.controller, params=task.overrides,
                                  scenario=task.scenario, step=task.step, stop=task.stop,
                                  algorithm="gauss-seidel", out=task.out / "cosim",
                                  summary_extra={"scenario": task.scenario}, warm=True)
    except CosimulationError as exc:  # the rows up to the failure are in cosim/result.csv
        outcome.cosim_error = str(exc)
        return outcome
    outcome.cosim = result.summary
    outcome.cosim_columns = {name: result.data[:, i] for i, name in enumerate(result.names)}
    outcome.deviation = ee_deviation(outcome.cosim_columns, ref.columns)
    return outcome


# -- the co-simulated system ----------------------------------------------------------------

def cosim_system(ssp: Path | None = None) -> tuple[Path | None, str]:
    """The .ssp to co-simulate and how it was found, or (None, why not).

    An explicit ``ssp`` is used as is. Otherwise the project's system, built
    from the current sources into the cache on first use (project.default_system:
    an archive of older sources is never compared with the current reference).
    """
    if ssp is not None:
        if not Path(ssp).exists():
            raise UserError(f"--ssp {ssp}: no such file or folder")
        return Path(ssp), f"the given system {ssp}"
    from ..project import default_system

    try:
        archive = default_system()
    except UserError as exc:
        return None, f"building the FMUs failed: {exc}"
    return archive, f"the project's system {archive}"


# -- the grid -------------------------------------------------------------------------------

def grid_tasks(out: Path, scenarios=SCENARIOS, controllers=CONTROLLERS, ssp: Path | None = None,
               lyapunov: bool = True, measurements=MEASUREMENTS, gain_designs: bool = True) -> list[Task]:
    tasks = [Task(s, c, out / "runs" / s / c, ssp) for s in scenarios for c in controllers]
    if "sensors" in measurements:
        tasks += [Task(s, c, out / "runs" / "sensors" / s / c, ssp, overrides=SENSORS, kind="sensors")
                  for s in scenarios for c in controllers]
    if lyapunov:
        for c in LYAPUNOV_CONTROLLERS:
            if c in controllers:
                tasks.append(Task("undisturbed", c, out / "runs" / "lyapunov" / c, None,
                                  overrides=(f"plant.x_ee_start={_offset_start():.17g}",), kind="lyapunov"))
    if gain_designs:
        tasks += decoupled_tasks(out, scenarios, controllers, lyapunov)
    return tasks


def decoupled_gains() -> tuple[str, ...]:
    """The paper-style decoupled gains as overrides: K_P = w^2 I, K_D = 2 zeta w I on the actuated
    coordinates s1, s2 and nothing on the others (w, zeta: fl's, gains.ssv)."""
    ctrl = component_parameters("undisturbed")["controller"]
    w, zeta, nq = float(ctrl["fl_omega"]), float(ctrl["fl_zeta"]), 4 + int(ctrl["n_modes"])
    return tuple(f"controller.{name}_{i + 1}_{j + 1}={(value if i == j and i < 2 else 0.0)!r}"
                 for name, value in (("KP", w * w), ("KD", 2.0 * zeta * w)) for i in range(nq) for j in range(nq))


def decoupled_tasks(out: Path, scenarios, controllers, lyapunov: bool) -> list[Task]:
    """The references of the claims again with the decoupled gains (the controllers that use K_P, K_D)."""
    gains = decoupled_gains()
    tasks = [Task(s, c, out / "runs" / "decoupled" / s / c, None, overrides=gains, kind="decoupled")
             for s in scenarios for c in controllers if c in DECOUPLED_CONTROLLERS]
    if lyapunov:
        tasks += [Task("undisturbed", c, out / "runs" / "decoupled" / "lyapunov" / c, None,
                       overrides=(f"plant.x_ee_start={_offset_start():.17g}", *gains), kind="decoupled-lyapunov")
                  for c in LYAPUNOV_CONTROLLERS if c in controllers]
    return tasks


def _offset_start() -> float:
    return float(component_parameters("undisturbed")["plant"]["x_ee_start"]) + LYAPUNOV_OFFSET


def run_grid(tasks: list[Task], workers: int = 2, progress: bool = True) -> list[Outcome]:
    """All tasks over ``workers`` warm processes, in the order given (a failing run raises)."""
    from tqdm import tqdm

    from ..sweep.pool import WorkerPool

    if workers < 1:
        raise UserError(f"--workers must be at least 1, got {workers}")
    outcomes: dict[int, Outcome] = {}
    index = {id(task): i for i, task in enumerate(tasks)}
    # A worker per core already uses the cores: BLAS single-threaded, so it does not oversubscribe them
    # (which also decides the last bits of its decompositions: the study's figures were made so).
    with WorkerPool(min(workers, len(tasks)) or 1, retries=0, env=blas_environment()) as pool, \
            tqdm(total=len(tasks), desc="paper", unit="run", disable=not progress) as bar:
        for done in pool.run(run_task, tasks):
            task = done.item
            where = f"{task.scenario}/{task.controller}"
            if done.interrupted:
                raise KeyboardInterrupt
            if done.crashed is not None:  # a crash inside an FMU takes its worker down
                raise UserError(f"the worker process of {where} died (a crash in native code, e.g. an FMU): "
                                f"{done.crashed}")
            if done.error is not None:
                raise UserError(f"{where}: {done.error}")
            outcomes[index[id(task)]] = done.value  # the pool hands back the very item given
            bar.set_postfix_str(where, refresh=False)
            bar.update()
    return [outcomes[i] for i in range(len(tasks))]


@dataclass
class Study:
    outcomes: list[Outcome]
    cosim_note: str                # where the co-simulated system came from, or why there is none
    cosimulated: bool
    wall_time_s: float

    @property
    def grid(self) -> list[Outcome]:
        return [o for o in self.outcomes if o.task.kind == "grid"]

    @property
    def sensor_runs(self) -> list[Outcome]:
        """The grid again with measurement = sensors (empty when the study ran the ideal one only)."""
        return [o for o in self.outcomes if o.task.kind == "sensors"]

    @property
    def lyapunov_runs(self) -> list[Outcome]:
        return [o for o in self.outcomes if o.task.kind == "lyapunov"]

    @property
    def decoupled_runs(self) -> list[Outcome]:
        """The claims' runs with the decoupled gains, as the claims read them (kind grid / lyapunov):
        their references, and the grid's own runs of the controllers the gains do not concern (fl)."""
        runs = [replace(o, task=replace(o.task, kind=o.task.kind.replace("decoupled-", "").replace("decoupled", "grid")))
                for o in self.outcomes if o.task.kind.startswith("decoupled")]
        if not runs:
            return []
        return runs + [o for o in self.grid if o.task.controller not in DECOUPLED_CONTROLLERS]


def run_study(out: Path, scenarios=SCENARIOS, controllers=CONTROLLERS, reference_only: bool = False,
              workers: int = 2, ssp: Path | None = None, progress: bool = True,
              measurements=MEASUREMENTS) -> Study:
    start = time.perf_counter()
    if workers < 1:
        raise UserError(f"--workers must be at least 1, got {workers}")
    for name in scenarios:
        if name not in SCENARIOS:
            raise UserError(f"unknown scenario '{name}' (choose from {', '.join(SCENARIOS)})")
    for name in controllers:
        if name not in CONTROLLERS:
            raise UserError(f"unknown controller '{name}' (choose from {', '.join(CONTROLLERS)})")
    if reference_only:
        system, note = None, "not run (--reference-only)"
    else:
        system, note = cosim_system(ssp)
    if "ideal" not in measurements or not set(measurements) <= set(MEASUREMENTS):
        raise UserError(f"the study runs the ideal measurement, and optionally the sensors (got {measurements})")
    tasks = grid_tasks(out, scenarios, controllers, system, measurements=measurements)
    outcomes = run_grid(tasks, workers, progress)
    return Study(outcomes, note, system is not None, time.perf_counter() - start)
