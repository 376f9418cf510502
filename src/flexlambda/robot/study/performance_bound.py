"""The physical limit: the least peak EE error any controller can reach for the EE force step.

The question is what the plant allows, not what a law achieves: given the
plant linearized along the feedforward path (model/linearize.py), the
controller's sample time and the drive limit, how small can the peak of
e_abs = |r_ee - r_d| be when the ``ee_force`` scenario's step (load.ssv:
A_step along dir from t_m + t_on to t_m + t_off) hits the EE? A linear
program over the input sequence answers it (scipy.optimize.linprog, HiGHS).

- **Dynamics.** Deviations from the feedforward motion: over each sample
  [t_k, t_k + h) the plant linearized at the feedforward state of the
  sample's midpoint, dx' = A x + B u + E f, discretized exactly for inputs
  held over the sample (zero-order hold, as the controller and the load's
  mean force over a step act); the error is e_k = C_k x_k with C at t_k
  (the feedforward puts the EE on the path, so the deviation is the error).
  The path matters: the step acts during the motion (0.3-0.6 s of the
  0.2-0.7 s motion), where the pose and the feedforward force change.
- **Information.** The deviation input may act from the first sample after
  the force starts (the sample at the onset reads a state the force has not
  moved yet), and from then on the whole future force is known exactly, its
  end included. Any causal controller, on the exact state or on the sensors,
  knows less, so no controller does better: a lower bound.
- **Drive limit.** The feedforward's held force plus the deviation input
  within [-u_max, u_max] on each drive.
- **Norm.** The Euclidean |e| is bounded from below by the polygonal norm
  p(e) = max_j d_j . e over ``directions`` unit vectors d_j evenly around
  the circle, and p(e) >= |e| cos(pi / directions). The LP minimizes the
  peak of p; its optimum is a lower bound of the Euclidean optimum, which
  lies within a factor 1 / cos(pi / directions) above it (0.48 % for 32).
- **Horizon.** The error counts at the sample instants (the recording
  step) from the onset over ``window`` (default 0.15 s; at most to the
  scenario's stop time). Dropping later instants only drops constraints,
  so a shorter window still gives a lower bound; the optimal error reaches
  the bound about 17 ms after the onset, and the window to the stop time
  (0.9 s, the step's end at 0.6 s included) raises it by 2e-5 relative at
  150 N.

The sine of eq. (19) is not part of it: the bound is that of the step
alone, the deviation from the run without it.

**On the sensors** (``detection``): a controller that reads the encoders
and the gauges cannot react to a step it cannot yet tell from their noise.
In the linearized plant what the readings say of the step does not depend
on the input (its effect on them is known and can be taken off), so the
evidence after the readings 1..j is the step's own reading response g_i
(open loop, delayed by the sensors' delay) against the noise:
d'_j^2 = sum_i g_i^T R^-1 g_i, R the sensors' variances (an encoder's
rounding as uniform noise of variance r^2 / 12, which holds while the carts
move many resolutions per sample, as mid-motion; the gauges' RMS squared).
d' is the distance between the readings with and without the step in noise
standard deviations: a test between the two that errs with probability
1 - c either way needs d' >= 2 z_c. The sensing bound lets the input act
from the first sample whose readings reach that (``free_from``). Everything
left out favours the controller: it is told the step's onset, shape and
direction, the state before the step exactly, the sine not at all, so it
detects no later than any real one; it is a bound for controllers that do
not act on a step before they can tell it at confidence c (one that does
acts as often on noise alone). With the noise to zero the first reading
tells it and the bound is the full-information one.

Command: ``flexlambda bound`` (the table of docs/results.md, "The physical
limit"; ``--controllers`` adds every controller's ``ee_force`` result as a
multiple of the bound).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ...cosim.errors import UserError
from ..model.linearize import hold_sampled, linearize
from ..model.loads import EEForceParameters, ee_force_average
from ..model.robot import RobotModel

DIRECTIONS = 32


@dataclass(frozen=True)
class SampledSystem:
    """x_{k+1} = Phi_k x_k + Gamma_k u_k + w_k, e_k = C_k x_k (k = 0..N-1; x_0 = 0, e at k = 0..N)."""

    Phi: np.ndarray  # (N, nx, nx)
    Gamma: np.ndarray  # (N, nx, nu)
    w: np.ndarray  # (N, nx): the disturbance's share of each step
    C: np.ndarray  # (N + 1, ny, nx)
    u_low: np.ndarray  # (N, nu): bounds of the input
    u_high: np.ndarray
    free_from: int = 1  # u_k = 0 before this step (what a causal controller cannot yet react to)


@dataclass(frozen=True)
class PeakBound:
    bound: float  # the LP's optimum: no input sequence gets the peak |e| below it
    peak: float  # the Euclidean peak of the LP's own input: an input reaches at most this
    u: np.ndarray  # (N, nu) that input
    e: np.ndarray  # (N + 1, ny) and its error


def sensing_limited(system: SampledSystem, first: int) -> SampledSystem:
    """The system whose input may react only from the sample ``first`` on (or later, if it already did)."""
    return replace(system, free_from=max(system.free_from, first))


def _unit_directions(ny: int, directions: int) -> np.ndarray:
    if ny == 1:
        return np.array([[1.0], [-1.0]])
    if ny == 2:
        angles = 2 * np.pi * np.arange(directions) / directions
        return np.column_stack([np.cos(angles), np.sin(angles)])
    raise ValueError("the error must have one or two components")


def minimum_peak(system: SampledSystem, directions: int = DIRECTIONS, method="highs",
                 error_scale: float = 1.0) -> PeakBound:
    """The least peak of |e_k| over the input sequences within the bounds (a linear program).

    ``error_scale``: the error's typical size; the LP works in units of it (HiGHS's
    tolerances are absolute: a millimetre problem solved in metres stops early).
    """
    from scipy import sparse
    from scipy.optimize import linprog

    Phi, Gamma, C = system.Phi, system.Gamma, system.C / error_scale
    N, nx, nu = Gamma.shape
    ny = C.shape[1]
    D = _unit_directions(ny, directions)
    # Variables: x_1..x_N (nx each), u_0..u_{N-1} (nu each), tau.
    n_x, n_u = N * nx, N * nu
    tau = n_x + n_u
    rows, cols, vals = [], [], []

    def put(r0, c0, block):
        r, c = np.nonzero(np.ones_like(block, bool))
        rows.extend(r0 + r)
        cols.extend(c0 + c)
        vals.extend(block[r, c])

    # x_{k+1} - Phi_k x_k - Gamma_k u_k = w_k
    for k in range(N):
        put(k * nx, k * nx, np.eye(nx))
        if k:
            put(k * nx, (k - 1) * nx, -Phi[k])
        put(k * nx, n_x + k * nu, -Gamma[k])
    A_eq = sparse.csr_matrix((vals, (rows, cols)), shape=(n_x, tau + 1))
    b_eq = system.w.reshape(-1)
    # d_j . C_k x_k - tau <= 0 for k = 1..N (x_0 = 0 gives e_0 = 0)
    rows, cols, vals = [], [], []
    m = len(D)
    for k in range(1, N + 1):
        put((k - 1) * m, (k - 1) * nx, D @ C[k])
        put((k - 1) * m, tau, -np.ones((m, 1)))
    A_ub = sparse.csr_matrix((vals, (rows, cols)), shape=(N * m, tau + 1))
    low, high = system.u_low.astype(float).copy(), system.u_high.astype(float).copy()
    if np.any(low > high):
        raise UserError("the drive limit leaves no input: the feedforward alone exceeds it")
    low[:system.free_from] = high[:system.free_from] = 0.0
    bounds = [(None, None)] * n_x + list(zip(low.reshape(-1), high.reshape(-1))) + [(0.0, None)]
    cost = np.zeros(tau + 1)
    cost[tau] = 1.0
    result = linprog(cost, A_ub=A_ub, b_ub=np.zeros(N * m), A_eq=A_eq, b_eq=b_eq, bounds=bounds,
                     method=method)
    if result.status != 0:
        raise UserError(f"the bound's linear program failed: {result.message}")
    x = np.vstack([np.zeros(nx), result.x[:n_x].reshape(N, nx)])
    e = np.einsum("kij,kj->ki", system.C, x)
    u = result.x[n_x:tau].reshape(N, nu)
    return PeakBound(float(result.x[tau]) * error_scale, float(np.linalg.norm(e, axis=1).max()), u, e)


# -- the robot's EE force step --------------------------------------------------------------

@dataclass(frozen=True)
class StepProblem:
    """The ee_force step along the feedforward path, sampled (limits apart)."""

    system: SampledSystem  # with the bounds of an unlimited drive
    u_hold: np.ndarray  # (N, 2) the feedforward's held force over each sample
    t: np.ndarray  # (N + 1,) the sample instants from the onset on
    h: float
    start: tuple  # (x at the onset, the model, the step's load parameters, the path at t): for a replay


WINDOW = 0.15  # [s] after the onset


def ee_force_step(parameters: dict[str, dict], window: float = WINDOW, stop: float = 0.9) -> StepProblem:
    """The sampled step problem of the ``ee_force`` parameters (study/system.py component_parameters)
    over ``window`` from the onset (at most to ``stop``)."""
    from ..control.controllers import build_controller

    plant_p, ctrl_p = parameters["plant"], parameters["controller"]
    model = RobotModel(plant_p)
    if int(ctrl_p["n_modes"]) != model.n:
        raise UserError("the bound linearizes the feedforward of the plant's own model: "
                        "give the controller the plant's n_modes")
    controller = build_controller(dict(ctrl_p, controller="ff"), model=model)
    table, h = controller.flexible, controller.h
    per = int(round(h / table.dt))
    load = EEForceParameters.from_mapping(parameters["load"])
    step_only = EEForceParameters(**{**vars(load), "A_sin": 0.0, "enabled": True})
    onset = load.t_m + load.t_on
    k0 = int(math.floor(onset / h + 1e-9))
    K = int(round(min(onset + window, stop) / h + 1e-9))
    if not k0 < K:
        raise UserError(f"the step starts at {onset:g} s: no sample of the window before the stop time {stop:g} s")
    holds = table.hold_means(h)
    N = K - k0
    nx = model.state_size
    Phi, Gamma, W = np.empty((N, nx, nx)), np.empty((N, nx, 2)), np.empty((N, nx))
    C = np.empty((N + 1, 2, nx))
    u_hold = np.empty((N, 2))

    def state_at(i):
        i = min(i, len(table.t) - 1)
        return model.state_from(table.q[i], table.qd[i]), table.u[i]

    for j in range(N + 1):
        k = k0 + j
        x_k, u_k = state_at(k * per)
        C[j] = linearize(model, x_k, u_k).C
        if j == N:
            break
        x_mid, u_mid = state_at(k * per + per // 2)
        lin = linearize(model, x_mid, u_mid)
        Phi[j], held = hold_sampled(lin.A, np.hstack([lin.B, lin.E]), h)
        Gamma[j], Psi = held[:, :2], held[:, 2:]
        W[j] = Psi @ np.asarray(ee_force_average(k * h, h, step_only))
        u_hold[j] = holds[min(k, len(holds) - 1)]
    # the input over the onset's sample was decided at its start, before the force: free from the next
    system = SampledSystem(Phi, Gamma, W, C, np.full((N, 2), -np.inf), np.full((N, 2), np.inf), free_from=1)
    path = np.array([table.r[min((k0 + j) * per, len(table.t) - 1)] for j in range(N + 1)])
    return StepProblem(system, u_hold, h * np.arange(k0, K + 1), h, (state_at(k0 * per)[0], model, step_only, path))


@dataclass(frozen=True)
class Detection:
    """How soon the sensors tell the step: d' after each reading, and the first sample that may react."""

    evidence: np.ndarray  # (N + 1,) d'_j after the readings 1..j (d'_0 = 0)
    threshold: float  # 2 z_c
    first: int | None  # the first j with d'_j >= threshold (None: not within the window)

    @classmethod
    def of(cls, response: np.ndarray, variances: np.ndarray, confidence: float) -> "Detection":
        """From the step's readings (rows g_j, j = 0..N, the reading at the onset first) and their noise."""
        from scipy.stats import norm

        if not 0.5 < confidence < 1.0:
            raise UserError(f"bound: the confidence must lie between 0.5 and 1, got {confidence:g}")
        d = evidence(response, variances)
        threshold = 2.0 * float(norm.ppf(confidence))
        reached = np.nonzero(d >= threshold)[0]
        return cls(d, threshold, int(reached[0]) if len(reached) else None)


def evidence(response: np.ndarray, variances: np.ndarray) -> np.ndarray:
    """d'_j = sqrt(sum_{i <= j} g_i^T R^-1 g_i) for readings g_i (rows, i = 0..N) with independent noise of
    ``variances``; a channel without noise that moves is infinite evidence."""
    with np.errstate(divide="ignore", invalid="ignore"):
        share = np.where(response != 0.0, response * response / variances, 0.0)
    return np.sqrt(np.cumsum(share.sum(axis=1)))


def detection(problem: StepProblem, sensor_params: dict, confidence: float = 0.95) -> Detection:
    """When the step's readings differ from those without it by 2 z_c noise standard deviations
    (sensor_params: the plant's sensors, sensors.ssv)."""
    from ..control.estimators import measurement_matrix
    from ..model.sensors import SensorParameters

    sensors = SensorParameters.from_mapping(sensor_params)
    model = problem.start[1]
    readings = measurement_matrix(model, sensors.gauges(model))
    s = problem.system
    x = np.zeros((len(s.C), s.Phi.shape[1]))
    for k in range(len(s.Phi)):
        x[k + 1] = s.Phi[k] @ x[k] + s.w[k]
    delay = int(round(sensors.measurement_delay / problem.h))
    response = np.zeros((len(x), readings.shape[0]))
    response[delay:] = x[:len(x) - delay] @ readings.T
    return Detection.of(response, sensors.reading_variances(), confidence)


def limited(problem: StepProblem, u_max: float) -> SampledSystem:
    """The problem's system with the drive limit: u_hold + u within [-u_max, u_max]."""
    s = problem.system
    return SampledSystem(s.Phi, s.Gamma, s.w, s.C, -u_max - problem.u_hold, u_max - problem.u_hold, s.free_from)


def replay(problem: StepProblem, u: np.ndarray) -> float:
    """The peak e_abs [m] of the nonlinear plant under the feedforward's held force plus ``u`` and the
    step, from the feedforward state at the onset: how far the linearization carries."""
    from ..model.plant import Plant

    x0, model, step_only, path = problem.start
    plant = Plant(model, x0, 5e-4)
    peak = 0.0
    sub = 10  # the load's mean force over 0.1 ms, as the reference couples it
    for j, t in enumerate(problem.t[:-1]):
        drive = problem.u_hold[j] + u[j]
        for i in range(sub):
            ti = t + i * problem.h / sub
            plant.advance(problem.h / sub, drive, ee_force_average(ti, problem.h / sub, step_only))
        peak = max(peak, float(np.hypot(*(plant.r_ee - path[j + 1]))))
    return peak
