"""The study's metrics and result columns (result.csv, summary.json: docs/interfaces.md §6)."""
from __future__ import annotations

import numpy as np

COLUMNS = ("time", "x_ee", "y_ee", "x_ee_d", "y_ee_d", "e_abs", "strain", "strain_d", "s1", "s2", "v1", "v2",
           "u1", "u2", "F_fric1", "F_fric2", "f_ee_x", "f_ee_y", "d_hat1", "d_hat2")


def e_abs(columns: dict) -> np.ndarray:
    """Absolute EE tracking error ||x_ee - x_ee_d|| [m]."""
    return np.hypot(np.asarray(columns["x_ee"]) - columns["x_ee_d"], np.asarray(columns["y_ee"]) - columns["y_ee_d"])


def strain_residual(time: np.ndarray, strain: np.ndarray, motion_end: float) -> float:
    """Half the peak-to-peak strain once the motion has ended (t > t_m + T)."""
    after = np.asarray(strain)[np.asarray(time) > motion_end + 1e-12]
    return float(0.5 * (after.max() - after.min())) if after.size else float("nan")


def drive_metrics(time: np.ndarray, u1: np.ndarray, u2: np.ndarray, u_max: float) -> dict:
    """Peak drive force [N] over both drives and the time [s] either drive spends at the limit.

    A row counts for the step that follows it (the command is held from it
    on, the last row for none); a drive is at the limit within 1e-9 relative
    of ``u_max``.
    """
    time, u = np.asarray(time, float), np.abs(np.column_stack([u1, u2]))
    peak = float(u.max()) if u.size else 0.0
    at_limit = (u >= u_max * (1 - 1e-9)).any(axis=1)[:-1]
    return {"u_peak": peak, "u_max": float(u_max), "time_at_limit_s": float(np.sum(np.diff(time)[at_limit]))}


def summarize(columns: dict, *, scenario: str, controller: str, step: float, stop: float, algorithm: str,
              wall_time: float, steps: int, motion_end: float, u_max: float = float("inf")) -> dict:
    err = e_abs(columns)
    return {
        "scenario": scenario,
        "controller": controller,
        "step": step,
        "stop": stop,
        "algorithm": algorithm,
        "e_abs_max": float(err.max()),
        "e_abs_rms": float(np.sqrt(np.mean(err**2))),
        "strain_residual": strain_residual(columns["time"], columns["strain"], motion_end),
        **drive_metrics(columns["time"], columns["u1"], columns["u2"], u_max),
        "wall_time_s": wall_time,
        "real_time_factor": stop / wall_time if wall_time > 0 else float("inf"),
        "steps": steps,
    }
