"""The closed loop as one monolithic simulation: the ground truth.

Plant, friction, EE load and controller are the same library objects the
FMUs wrap, stepped in one loop without any FMU in between:

- the controller samples every ``sample_time`` and holds its output; it
  reads the plant's exact q, q' (``measurement = ideal``) or the sensor
  model's channels (model/sensors.py, the plant's parameters; read at the
  sample instants, as the plant FMU reads them at the end of each step);
- the plant's model is its own (``plant.n_modes``): a one-mode controller
  on a plant with more modes reads, with ``ideal``, what the plant FMU
  reports, the tip deflection as its elastic coordinate
  (model/plant.py one_mode_coordinates);
- plant and friction are coupled at a fine ``coupling_step`` (0.1 ms): the
  bristle state advances exactly with the cart velocity held over the
  substep, and its mean force acts on the plant over the same substep; the
  EE force enters as its mean over the substep;
- a row is recorded every ``step`` (the communication step of the
  co-simulation it is compared with), with the values at that instant and
  the drive force applied from it on.
"""
from __future__ import annotations

import collections
import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..control.controllers import build_controller
from ..control.estimators import whole_samples
from ..control.observers import PaperObserver
from ...cosim.errors import UserError
from ..model.friction import LuGre, LuGreParameters
from ..model.coupled import CoupledPlant
from ..model.loads import EEForceParameters
from ..model.plant import Plant, one_mode_coordinates, start_state
from ..model.robot import RobotModel
from ..model.sensors import SensorModel
from .estimates import DisturbanceRecorder
from .metrics import COLUMNS, summarize

_EPS = 1e-9


@dataclass
class RunResult:
    columns: dict[str, np.ndarray]
    summary: dict = field(default_factory=dict)
    disturbance: dict[str, np.ndarray] | None = None  # study/estimates.py: the true one and the estimates


def _multiple(big: float, small: float, what: str) -> int:
    k = int(round(big / small))
    if k < 1 or abs(k * small - big) > 1e-9 * big:
        raise UserError(f"{what} ({big:g} s) must be a whole multiple of {small:g} s")
    return k


def _common_substep(step: float, sample: float, limit: float) -> float:
    """The largest substep <= ``limit`` that divides both the recording step and the sample time."""
    for n in range(1, 100000):
        dt = sample / n
        if dt <= limit * (1 + 1e-12):
            ratio = step / dt
            if abs(ratio - round(ratio)) < 1e-9 * max(1.0, ratio) and round(ratio) >= 1:
                return dt
    raise UserError(f"no common substep of the step ({step:g} s) and the sample time ({sample:g} s)")


def run_reference(parameters: dict[str, dict], *, step: float = 1e-3, stop: float = 0.9,
                  coupling_step: float = 1e-4, scenario: str = "", progress=None,
                  lyapunov: bool = True, estimates: bool = False, drive_delay: float = 0.0) -> RunResult:
    """Simulate the closed loop; ``parameters`` maps component names (plant,
    friction, load, controller) to their parameter dicts. ``lyapunov=False``
    leaves out the Lyapunov column (a diagnostic that costs about as much as
    the controller); ``estimates=True`` records the true disturbance and the
    observers' estimates (study/estimates.py: the study's runs). ``drive_delay``
    [s], a whole number of the controller's samples, makes the drives apply each
    command that much later, as drives behind a link do (the hil-emulator's: one
    sample); the recorded u is the command, as the co-simulation records it."""
    if not (step > 0 and math.isfinite(step)):
        raise UserError(f"the step must be a positive number, got {step}")
    if not (stop > 0 and math.isfinite(stop)):
        raise UserError(f"the stop time must be a positive number, got {stop}")
    wall0 = time.perf_counter()
    loop = ClosedLoop(parameters, step=step, coupling_step=coupling_step, lyapunov=lyapunov, estimates=estimates,
                      drive_delay=drive_delay)
    setup = time.perf_counter() - wall0
    try:
        rows = loop.run(stop, progress)
    except (RuntimeError, ValueError, FloatingPointError) as exc:  # the closed loop left the workspace
        raise UserError(f"the simulation failed: {exc}") from None
    wall = time.perf_counter() - wall0
    summary = summarize(rows, scenario=scenario, controller=loop.controller.kind, step=step, stop=stop,
                        algorithm="monolithic", wall_time=wall, steps=len(rows["time"]) - 1,
                        motion_end=loop.controller.traj.t_end, u_max=loop.controller.u_max)
    summary["setup_time_s"] = setup
    return RunResult(rows, summary, loop.disturbance.columns if loop.disturbance is not None else None)


class ClosedLoop:
    """Plant, friction, load and controller of one run, stepped together."""

    def __init__(self, parameters: dict[str, dict], *, step: float, coupling_step: float, lyapunov: bool,
                 estimates: bool = False, drive_delay: float = 0.0):
        plant_p, ctrl_p = parameters["plant"], parameters["controller"]
        model = RobotModel(plant_p)
        n_ctrl = int(ctrl_p["n_modes"])
        if n_ctrl not in (1, model.n):  # the plant FMU's interface: a one-mode model's coordinates
            raise UserError(f"a controller of {n_ctrl} modes needs a plant of as many "
                            f"(plant.n_modes = {model.n}); only a one-mode controller runs on any plant")
        self.plant = Plant(model, start_state(model, plant_p),
                           float(plant_p.get("internal_step", 5e-4)))
        self.controller = build_controller(ctrl_p, model=model if ctrl_p is plant_p else RobotModel(ctrl_p))
        # the plant's sensors, read only when the controller reads them
        self.sensors = SensorModel(plant_p) if self.controller.measurement == "sensors" else None
        self._one_mode_view = self.controller.model.n != model.n
        self.friction_p = LuGreParameters.from_mapping(parameters["friction"])
        self.load_p = EEForceParameters.from_mapping(parameters["load"])
        self.friction = LuGre(self.friction_p)
        self._lyapunov = lyapunov
        self.drive_delay = whole_samples("drive_delay", float(drive_delay), self.controller.h)
        self._estimates = estimates
        self.disturbance: DisturbanceRecorder | None = None
        h_ctrl = self.controller.h
        disturbed = self.friction_p.enabled or self.load_p.enabled
        self.dt = _common_substep(step, h_ctrl, coupling_step if disturbed else min(step, h_ctrl))
        self.per_sample = _multiple(h_ctrl, self.dt, "the controller's sample time")
        self.per_record = _multiple(step, self.dt, "the step")

    def run(self, stop: float, progress=None) -> dict[str, np.ndarray]:
        plant, controller, dt = self.plant, self.controller, self.dt
        n_sub = int(round(stop / dt))
        n_rows = n_sub // self.per_record + 1
        rows = {name: np.zeros(n_rows) for name in COLUMNS}
        probe = LyapunovProbe(controller, plant.model) if self._lyapunov else None
        record = self.disturbance = DisturbanceRecorder(plant.model, controller, n_rows) if self._estimates else None
        # the plant's state at each row, from which both compute their columns after the run
        nq = plant.model.nq
        states = np.zeros((n_rows, 2 * nq)) if probe is not None or record is not None else None
        # the substeps between two samples or records run in the kernel (model/coupled.py)
        coupled = CoupledPlant(plant, self.friction if self.friction_p.enabled else None,
                               self.load_p if self.load_p.enabled else None)
        F_fric, f_ee = coupled.F_fric, coupled.f_ee  # updated in place
        per_sample, per_record = self.per_sample, self.per_record
        u = np.zeros(2)
        commands = collections.deque(np.zeros(2) for _ in range(self.drive_delay))  # on their way to the drives
        applied = u
        row = i = 0
        while True:
            t = i * dt
            if i % per_sample == 0:
                y = self.sensors.read(t, plant.q, plant.qd) if self.sensors is not None else None
                q, qd = one_mode_coordinates(plant.model, plant.q, plant.qd) if self._one_mode_view \
                    else (plant.q, plant.qd)
                u = controller.sample(t, y, q, qd)
                if commands:
                    commands.append(np.array(u, float))
                    applied = commands.popleft()
                else:
                    applied = u
            if i % per_record == 0:
                _record(rows, row, t, plant, controller, u, F_fric, f_ee)
                if states is not None:
                    states[row, :nq], states[row, nq:] = plant.q, plant.qd
                if record is not None:
                    record.record(row, t)
                row += 1
                if progress is not None:
                    progress(t / stop)
            if i == n_sub:
                break
            following = min((i // per_sample + 1) * per_sample, (i // per_record + 1) * per_record, n_sub)
            coupled.advance(i, following - i, dt, applied)
            i = following
        if states is not None:
            pair = lambda a, b: np.column_stack([rows[a], rows[b]])  # noqa: E731
            F, f = pair("F_fric1", "F_fric2"), pair("f_ee_x", "f_ee_y")
            if probe is not None:
                rows["lyapunov"] = probe.values(rows["time"], states, F, f, pair("d_hat1", "d_hat2"))
            if record is not None:
                record.finish(states[:, :nq], F, f)
        return rows


def _record(rows, k, t, plant, controller, u, F_fric, f_ee):
    xd, yd, eps_d = controller.desired(t)
    values = {"time": t, "x_ee": plant.r_ee[0], "y_ee": plant.r_ee[1], "x_ee_d": xd, "y_ee_d": yd,
              "strain": plant.strain, "strain_d": eps_d, "s1": plant.q[0], "s2": plant.q[1],
              "v1": plant.qd[0], "v2": plant.qd[1], "u1": u[0], "u2": u[1], "F_fric1": F_fric[0],
              "F_fric2": F_fric[1], "f_ee_x": f_ee[0], "f_ee_y": f_ee[1], "d_hat1": controller.d_hat[0],
              "d_hat2": controller.d_hat[1]}
    values["e_abs"] = float(np.hypot(values["x_ee"] - xd, values["y_ee"] - yd))
    for name, value in values.items():
        rows[name][k] = value


class LyapunovProbe:
    """The paper's V, eq. (6) (and eq. (16) with the observer), along a run.

    V = e_a'^T P e_a' + e_a^T A e_a (+ e_d^T H e_d), A = P K_Pa, e_d = d_a - d_hat_a
    with d_a the true disturbance projected on the actuated joints (eq. 12),
    known here because the simulation knows the friction and the EE force.
    V follows for all rows of a run at once, from the plant's state at each row
    and the row's forces and d_hat.
    """

    def __init__(self, controller, model: RobotModel):
        self.controller = controller
        self.model = model
        self.active = hasattr(controller, "K_P")
        if self.active:
            obs = getattr(controller, "observer", None)
            self.P = obs.P if isinstance(obs, PaperObserver) else np.eye(2)
            self.A = self.P @ controller.K_P[:2, :2]
            self.H = np.linalg.inv(obs.gain_matrix) if isinstance(obs, PaperObserver) else None

    def values(self, times, states, F, f_ee, d_hat) -> np.ndarray:
        """V at each row: its time, the plant's state [q, qd] (N x 2 nq), the friction F and the EE force
        f_ee (N x 2 each), the controller's d_hat (N x 2)."""
        if not self.active:
            return np.full(len(times), np.nan)
        nq = self.model.nq
        desired = [self.controller.table.sample(t) for t in times]
        e = states[:, :2] - np.array([q_d[:2] for q_d, _, _, _ in desired])  # the drives: any plant's modes
        ed = states[:, nq:nq + 2] - np.array([qd_d[:2] for _, qd_d, _, _ in desired])
        V = np.einsum("ki,ij,kj->k", ed, self.P, ed) + np.einsum("ki,ij,kj->k", e, self.A, e)
        if self.H is not None:
            e_d = self.model.actuated_disturbance(states, F, f_ee) - d_hat
            V += np.einsum("ki,ij,kj->k", e_d, self.H, e_d)
        return V
