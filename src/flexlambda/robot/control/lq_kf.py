"""``lq-kf``: an LQ regulator of the EE error along the path, on nlc-kf's filter.

nlc-kf (control/nlc_kf.py) runs nlc-mdob's law, whose LQR gains were
designed for stiffness at one pose, not for the EE error under a load.
``lq-kf`` keeps its filter (the state and the disturbance
w = [d, e, s, s'/omega] from the sensors) and replaces the law by one that
minimizes the EE error directly (control/tracking_design.py):

    u_k = sat(u_ff,k + K_k [x_k - x_ff,k; u_{k-1} - u_ff,k-1; w_k - w_ff,k]),

u_ff,k the flexible feedforward's force held over sample k, x_ff,k its
state at the sample, u_{k-1} the force applied over the last sample (after
the limit: nothing winds up), w_ff,k what the design's model takes for a
disturbance along the path, K_k the gain of a Riccati recursion along the
path (scheduled per sample), sat the drive limit. The filter and the gains
are designed on the robot model with its EE mass scaled by
``lq_design_mass_factor`` (a lighter EE than the design's is what
destabilizes an estimator-based loop; docs/control.md §10); the filter's
``kf_*`` parameters may be set apart for it as ``lq_kf_*``. A sample is
one call of the kernel's controller block, kind LR_KIND_LQ_KF
(kernel/controller_block.c: nlc-kf's filter step, then the law
``lr_tracking_law`` of kernel/tracking_law.c with the sample's row); the
law's tables travel in the blob (sections ``lq_gains``, ``lq_x_ff``,
``lq_u_ff``, ``lq_w_ff``), so the native Controller FMU runs it too.
"""
from __future__ import annotations

import hashlib
import json

import numpy as np

from ...cosim.errors import UserError
from ..cache import cached_arrays, user_cache_file
from ..model.robot import RobotModel
from .disturbance_model import weights_from as filter_weights
from .nlc_kf import NlcKalman
from .tracking_design import tracking_gains, weights_from

_DESIGN_VERSION = 4  # part of the cache key: the design's code


def _design_key(model, table, h: float, rows: int, params: dict, omega: float) -> str:
    digest = hashlib.sha256()
    for array in (model.p, table.t, table.q, table.qd, table.u):
        digest.update(np.ascontiguousarray(array, float).tobytes())
    payload = {"version": _DESIGN_VERSION, "h": h, "rows": rows, "omega": omega,
               "weights": weights_from(params), "tables": digest.hexdigest()}
    return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()[:20]


class LqKalman(NlcKalman):
    """The LQ law on :class:`DisturbanceFilter`'s estimate; see the module docstring."""

    kind = kernel_kind = "lq-kf"
    rest_filter = False  # its loop stays stable at rest with more modes (docs/results.md)

    def __init__(self, model, traj, params, **kwargs):
        # the filter's parameters: nlc-kf's, each replaced by its lq_kf_* namesake where one is given
        filter_params = {**params, **{name[3:]: value for name, value in params.items() if name.startswith("lq_kf_")}}
        # filter and gains may be designed for another EE mass than the model's (a lighter EE than the
        # design's destabilizes the loop, a heavier one less: docs/control.md §10); the feedforward
        # stays the model's
        factor = float(params["lq_design_mass_factor"])
        if not factor > 0:
            raise UserError("controller: lq_design_mass_factor must be positive")
        if factor != 1.0:
            model = RobotModel({**model.params, "m_ee": factor * float(model.params["m_ee"])})
        self._design_params = params
        self._omega = filter_weights(filter_params)["omega"]
        super().__init__(model, traj, filter_params, **kwargs)  # the block's blob holds the design (below)
        self._k = 0  # the tables' row of the last sample (disturbance_estimate)

    def _design(self) -> None:
        """The law's tables (cached): at the block's construction, so that its blob carries them."""
        model, params, omega = self.model, self._design_params, self._omega
        rows = self._last_row + 1

        key = _design_key(model, self.flexible, self.h, rows, params, omega)
        tables = cached_arrays(user_cache_file(f"lq-kf-{key}.npz"),
                               lambda: tracking_gains(model, self.flexible, self.h, rows, params, omega))
        self.gains, self.x_ff, self.u_ff, self.w_ff = (np.ascontiguousarray(tables[name])
                                                       for name in ("gains", "x_ff", "u_ff", "w_ff"))

    def blob_sections(self) -> dict[str, np.ndarray]:
        """nlc-kf's sections and the law's tables: K per sample (rows x 2 (nx + 2 + nw)), x_ff (rows x nx),
        u_ff (rows x 2), w_ff (rows x nw)."""
        if not hasattr(self, "gains"):
            self._design()
        return {**super().blob_sections(), "lq_gains": self.gains.reshape(len(self.gains), -1),
                "lq_x_ff": self.x_ff, "lq_u_ff": self.u_ff, "lq_w_ff": self.w_ff}

    def _row(self, k: int) -> int:
        """The tables' row of sample k, as the block takes it: clamped to them (the last after the motion)."""
        self._k = min(max(k, 0), len(self.gains) - 1)
        return self._k

    def known_step(self, k: int) -> np.ndarray | None:
        """The change of [d, e] over the sample that ends at k that the filter predicts rather than
        learns: w_ff's, the design's own EE mass along the path (kernel/controller_block.c known_step)."""
        if k < 1:
            return None
        m, last = 2 + self.model.n, len(self.w_ff) - 1
        return self.w_ff[min(k, last), :m] - self.w_ff[min(k - 1, last), :m]

    def sample(self, t, y=None, q=None, qd=None):
        """One call of the block (kind LR_KIND_LQ_KF): the filter's step, then the law of the sample's row
        (with an actuation delay, the row of the sample its command takes effect at)."""
        self._row(int(round(t / self.h)) + self.ahead)
        return super().sample(t, y, q, qd)

    def law(self, k: int, x: np.ndarray | None = None) -> np.ndarray:
        """u_k from the filter's last estimate (or the independent state ``x`` given instead, its
        disturbance still the filter's) and the force applied over the last sample, limited: the
        block's law alone (lr_controller_update)."""
        x = self.filter.z[:self.filter.nx] if x is None else x
        self._row(k + self.ahead)
        return self.block.update(k, k * self.h, *self.model.expand(x), self._table_reference)

    def update(self, t, q, qd):
        """The law at sample instant t on (q, qd) as given, with the filter's disturbance."""
        self._row(int(round(t / self.h)) + self.ahead)
        return super().update(t, q, qd)

    def disturbance_estimate(self) -> np.ndarray:
        """The estimated generalized disturbance force on p = [s1, s2, qe...] at the last sample: d on the
        carts and e on the modes, less what the design's own EE mass makes of the path (w_ff), and the
        sine's (J T)^T s."""
        n, w = self.model.n, self.filter.disturbance
        return (w[:2 + n] - self.w_ff[self._k, :2 + n]) + self.filter.map @ w[2 + n:4 + n]

