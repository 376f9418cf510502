"""The true disturbance on the independent coordinates next to each observer's estimate of it.

On p = [s1, s2, qe] (the plant's independent coordinates) the disturbance of
the study's scenarios is the generalized force

    Q_p = T^T (B F_fric + J^T f_ee) = [F_fric, 0] + (J T)^T f_ee      T = dq/dp

(friction on the carts, the EE force through the EE Jacobian J), the force
the monolithic reference applies and therefore knows. A controller with an
observer reports its estimate of the same quantity through
``disturbance_estimate()`` (n_p = 2 + n values, the controller's n; how each
observer's own quantity maps into p: docs/control.md); with the sensors the
state estimator's cart force d (docs/control.md §6) is a further estimate of
the carts' part. :class:`DisturbanceRecorder` records them on the
reference's rows; run_task writes them as ``disturbance.csv`` beside the
run's result.csv (which stays as it was), figures.py draws them.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ...cosim.master.output import ResultFile

FILE_NAME = "disturbance.csv"


def coordinate_names(n: int) -> list[str]:
    return ["s1", "s2", *(f"qe{i}" for i in range(1, n + 1))]


def true_disturbance(model, q, F_fric, f_ee) -> np.ndarray:
    """Q_p (2 + n): the friction and the EE force as the generalized force on p at q (the kernel's
    RobotModel.true_disturbance, for one configuration)."""
    return model.true_disturbance(np.atleast_2d(q), np.atleast_2d(F_fric), np.atleast_2d(f_ee))[0]


def estimate_of(controller) -> np.ndarray | None:
    """The controller's estimate of Q_p at its last sample, or None (no observer)."""
    hook = getattr(controller, "disturbance_estimate", None)
    return None if hook is None else hook()


class DisturbanceRecorder:
    """Q_p, the controller's estimate and the state estimator's d, one row per recorded instant.

    The estimates are the controller's state at the instant, so they are copied as the run goes; Q_p
    needs only the configuration and the forces, and :meth:`finish` computes it for all rows in one
    kernel call."""

    def __init__(self, plant_model, controller, n_rows: int):
        self.plant_model, self.controller = plant_model, controller
        n_true = 2 + plant_model.n
        self.names = ["time", *(f"Q_{c}" for c in coordinate_names(plant_model.n))]
        self.has_estimate = estimate_of(controller) is not None
        if self.has_estimate:
            self.names += [f"Q_hat_{c}" for c in coordinate_names(controller.model.n)]
        self.has_estimator = getattr(controller, "estimator", None) is not None
        if self.has_estimator:
            self.names += ["d_est1", "d_est2"]
        self.data = np.zeros((n_rows, len(self.names)))
        self._n_true = n_true

    def record(self, k: int, t: float) -> None:
        """The estimates at row k (time t)."""
        row = self.data[k]
        row[0] = t
        at = 1 + self._n_true
        if self.has_estimate:
            est = estimate_of(self.controller)
            row[at:at + len(est)] = est
            at += len(est)
        if self.has_estimator:
            row[at:at + 2] = self.controller.estimator.disturbance

    def finish(self, q, F_fric, f_ee) -> None:
        """Q_p of every row from the plant's configuration q (N x nq), the friction and the EE force there."""
        self.data[:, 1:1 + self._n_true] = self.plant_model.true_disturbance(q, F_fric, f_ee)

    @property
    def columns(self) -> dict[str, np.ndarray]:
        return {name: self.data[:, i] for i, name in enumerate(self.names)}


def write_disturbance(folder: Path, columns: dict[str, np.ndarray]) -> Path:
    """``disturbance.csv`` in a run's folder (the reference's)."""
    path = Path(folder) / FILE_NAME
    result = ResultFile(path, list(columns))
    try:
        result.append(np.column_stack([columns[name] for name in columns]))
    finally:
        result.close()
    return path
