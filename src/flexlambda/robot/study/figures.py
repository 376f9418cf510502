"""The study's figures, matching the paper's Fig. 6-13 (PNG, on the paper's time axis t - t_m).

Per task: the absolute EE tracking error of every controller (Fig. 6, 8, 10,
12) and the strain at the gauge with the desired strain, with a zoom on the
end of the motion (Fig. 7, 9, 11, 13). Besides those: the co-simulation's
deviation from the monolithic reference, the Lyapunov function of the
initial-error runs, the drive forces (peak per run, ideal measurement and
on the sensors, against the drive limit, with the time at the limit; the
forces along the combined task on the sensors), and per disturbed task the
true disturbance on p = [s1, s2, qe1] next to each observer's estimate
(study/estimates.py).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ...cosim.errors import UserError

# (e-abs figure, strain figure) of the paper per task
PAPER_FIGURES = {"undisturbed": (6, 7), "friction": (8, 9), "ee_force": (10, 11), "combined": (12, 13)}
TASK_TITLES = {"undisturbed": "undisturbed system", "friction": "friction in the prismatic joints",
               "ee_force": "force on the end-effector", "combined": "friction and EE force"}
COLORS = {"ff": "tab:gray", "fl": "tab:red", "nlc": "tab:blue", "nlc-dob": "tab:green", "nlc-mdob": "tab:orange", "nlc-kf": "tab:purple", "lq-kf": "tab:brown"}
STYLES = {"fl": "-", "nlc": "-", "nlc-dob": "--", "nlc-mdob": "-", "nlc-kf": "-", "lq-kf": "-", "ff": ":"}
ZOOM = (0.4, 0.7)       # t - t_m [s]: the end of the motion and after
STEP_WINDOW = (0.1, 0.4)  # t - t_m [s]: g(t) = 1 in eq. (20)
MICRO = 1e6


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _axis(outcome) -> np.ndarray:
    return outcome.columns["time"] - outcome.motion["t_m"]


def _shade(ax, scenario: str) -> None:
    ax.axvspan(0.0, 0.5, color="0.93", zorder=0, label="_motion")
    if scenario in ("ee_force", "combined"):
        ax.axvspan(*STEP_WINDOW, color="tab:purple", alpha=0.08, zorder=0, label="EE force step g(t)=1")


def _source(outcomes) -> str:
    return "co-simulation" if all(o.cosim_columns is not None for o in outcomes) else "monolithic reference"


def e_abs_figure(scenario: str, outcomes, path: Path) -> Path:
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(8, 4.5), constrained_layout=True)
    _shade(ax, scenario)
    peaks = []
    for o in outcomes:
        err = o.columns["e_abs"] * 1e3
        peaks.append(err.max())
        ax.semilogy(_axis(o), np.maximum(err, 1e-12), STYLES.get(o.task.controller, "-"),
                    color=COLORS.get(o.task.controller), lw=1.4,
                    label=f"{o.task.controller} (max {err.max():.3g} mm)")
    positive = [p for p in peaks if p > 0]
    if positive:
        ax.set_ylim(10 ** (np.floor(np.log10(min(positive))) - 1), 10 ** (np.ceil(np.log10(max(positive))) + 0.3))
    ax.set_xlim(_axis(outcomes[0])[0], _axis(outcomes[0])[-1])
    ax.set_xlabel("t − t_m [s]")
    ax.set_ylabel("e-abs [mm] (log scale)")
    fig_no = PAPER_FIGURES[scenario][0]
    ax.set_title(f"Fig. {fig_no} — absolute EE tracking error, {TASK_TITLES[scenario]} ({_source(outcomes)})")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="upper left", fontsize=9)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def strain_figure(scenario: str, outcomes, path: Path) -> Path:
    """Strain with the desired strain, and the zoom on the end of the motion.

    The zoom's scale is set by the flexible-model controllers; a curve that
    leaves it (``fl`` oscillates by far more) is clipped and its amplitude
    given in the legend.
    """
    plt = _pyplot()
    fig, (full, zoom) = plt.subplots(1, 2, figsize=(12, 4.5), constrained_layout=True,
                                     gridspec_kw={"width_ratios": [3, 2]})
    _shade(full, scenario)
    desired = _desired_strains(outcomes)
    for ax in (full, zoom):
        for label, (t, eps_d) in desired.items():
            ax.plot(t, eps_d * MICRO, "k:" if "rigid" in label else "k--", lw=1.2, label=label)
    in_zoom = []
    for o in outcomes:
        t = _axis(o)
        eps = o.columns["strain"] * MICRO
        window = (t >= ZOOM[0]) & (t <= ZOOM[1])
        amplitude = 0.5 * (eps[t > 0.5].max() - eps[t > 0.5].min()) if np.any(t > 0.5) else float("nan")
        style = dict(color=COLORS.get(o.task.controller), ls=STYLES.get(o.task.controller, "-"), lw=1.3)
        full.plot(t, eps, label=o.task.controller, **style)
        zoom.plot(t[window], eps[window], label=f"{o.task.controller} (±{amplitude:.3g} µstrain after the motion)",
                  **style)
        if o.task.controller != "fl":
            in_zoom.append(eps[window])
    for t, eps_d in desired.values():
        in_zoom.append(eps_d[(t >= ZOOM[0]) & (t <= ZOOM[1])] * MICRO)
    if in_zoom:
        lo, hi = min(map(np.min, in_zoom)), max(map(np.max, in_zoom))
        pad = 0.15 * (hi - lo) + 0.5
        zoom.set_ylim(lo - pad, hi + pad)
    zoom.set_xlim(*ZOOM)
    full.set_xlim(_axis(outcomes[0])[0], _axis(outcomes[0])[-1])
    for ax in (full, zoom):
        ax.set_xlabel("t − t_m [s]")
        ax.grid(True, alpha=0.3)
    full.set_ylabel("strain at the gauge [µstrain = 1e-6]")
    full.legend(loc="upper left", fontsize=8)
    zoom.legend(loc="lower left", fontsize=7)
    zoom.set_title("zoom: end of the motion (0.5 s) and after", fontsize=10)
    fig_no = PAPER_FIGURES[scenario][1]
    fig.suptitle(f"Fig. {fig_no} — strain of the long link, {TASK_TITLES[scenario]} ({_source(outcomes)})")
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _desired_strains(outcomes) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The flexible feedforward's desired strain, and the rigid one of ``fl`` if it differs."""
    found = {}
    for o in outcomes:
        label = "desired, rigid model (fl)" if o.task.controller == "fl" else "desired (flexible feedforward)"
        if label not in found:
            found[label] = (_axis(o), np.asarray(o.columns["strain_d"]))
    rigid = found.get("desired, rigid model (fl)")
    if rigid is not None and "desired (flexible feedforward)" in found:
        flexible = found["desired (flexible feedforward)"][1]
        if len(flexible) == len(rigid[1]) and np.allclose(flexible, rigid[1], atol=1e-9):
            del found["desired, rigid model (fl)"]
    return found


def deviation_figure(by_scenario: dict, path: Path) -> Path | None:
    """Co-simulation vs reference: ||x_ee,cosim - x_ee,ref|| over time, per task."""
    plt = _pyplot()
    panels = [(s, [o for o in runs if o.cosim_columns is not None]) for s, runs in by_scenario.items()]
    panels = [(s, runs) for s, runs in panels if runs]
    if not panels:
        return None
    fig, axes = plt.subplots(len(panels), 1, figsize=(8, 2.4 * len(panels)), sharex=True, constrained_layout=True,
                             squeeze=False)
    for ax, (scenario, runs) in zip(axes[:, 0], panels):
        for o in runs:
            c, r = o.cosim_columns, o.ref_columns
            n = min(len(c["time"]), len(r["time"]))
            dev = np.hypot(c["x_ee"][:n] - r["x_ee"][:n], c["y_ee"][:n] - r["y_ee"][:n]) * 1e3
            ax.plot(c["time"][:n] - o.motion["t_m"], dev, color=COLORS.get(o.task.controller),
                    ls=STYLES.get(o.task.controller, "-"), label=f"{o.task.controller} (max {dev.max():.3g} mm)")
        ax.axhline(0.05, color="k", lw=0.8, ls=":", label="0.05 mm")
        ax.set_ylabel("deviation [mm]")
        ax.set_title(TASK_TITLES[scenario], fontsize=10)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="upper left")
    axes[-1, 0].set_xlabel("t − t_m [s]")
    fig.suptitle("co-simulation (1 ms) vs monolithic reference: EE position deviation")
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def lyapunov_figure(runs, path: Path) -> Path | None:
    """V along the initial-error runs (undisturbed, plant started off the desired start)."""
    if not runs:
        return None
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(8, 4), constrained_layout=True)
    for o in runs:
        V = o.ref_columns["lyapunov"]
        ax.semilogy(o.ref_columns["time"] - o.motion["t_m"], np.maximum(V, 1e-300),
                    color=COLORS.get(o.task.controller), ls=STYLES.get(o.task.controller, "-"),
                    label=o.task.controller)
    ax.set_xlabel("t − t_m [s]")
    ax.set_ylabel("V, eq. (6) / (16)")
    ax.set_title("Lyapunov function, undisturbed, plant started 1 mm off the desired start")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def deflection_figure(scenario: str, outcomes, path: Path) -> Path | None:
    """fl's error split into the carts' part and the link's deflection, next to the deflection
    the flexible feedforward plans (nlc)."""
    from .analysis import error_split

    runs = {o.task.controller: o for o in outcomes if "x_ee_rigid" in o.ref_columns}
    if "fl" not in runs:
        return None
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(8, 4.5), constrained_layout=True)
    _shade(ax, scenario)
    fl = runs["fl"]
    t = fl.ref_columns["time"] - fl.motion["t_m"]
    cart, bend = error_split(fl.ref_columns)
    ax.plot(t, fl.ref_columns["e_abs"] * 1e3, color=COLORS["fl"], lw=1.6, label="fl: e-abs")
    ax.plot(t, bend * 1e3, color=COLORS["fl"], ls="--", label="fl: link deflection at the EE ‖r − r_rigid‖")
    ax.plot(t, cart * 1e3, color=COLORS["fl"], ls=":", label="fl: carts' part ‖r_rigid − r_d‖")
    if "nlc" in runs:
        nlc = runs["nlc"]
        _, planned = error_split(nlc.ref_columns)
        ax.plot(nlc.ref_columns["time"] - nlc.motion["t_m"], planned * 1e3, color=COLORS["nlc"], ls="--",
                label="nlc: link deflection (planned by the flexible feedforward)")
        ax.plot(nlc.ref_columns["time"] - nlc.motion["t_m"], nlc.ref_columns["e_abs"] * 1e3, color=COLORS["nlc"],
                label="nlc: e-abs")
    ax.set_xlim(t[0], t[-1])
    ax.set_xlabel("t − t_m [s]")
    ax.set_ylabel("[mm]")
    ax.set_title(f"Where fl's error comes from, {TASK_TITLES[scenario]} (monolithic reference)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def observer_figure(scenario: str, outcomes, path: Path) -> Path | None:
    """Under the EE force: the force, the observers' estimates on the carts, and e-abs."""
    runs = {o.task.controller: o for o in outcomes}
    shown = [c for c in ("nlc", "nlc-dob", "nlc-mdob", "nlc-kf", "lq-kf") if c in runs]
    if "nlc-dob" not in runs:
        return None
    plt = _pyplot()
    fig, (force, est, err) = plt.subplots(3, 1, figsize=(8, 8), sharex=True, constrained_layout=True)
    first = runs[shown[0]]
    t0 = first.ref_columns["time"] - first.motion["t_m"]
    force.plot(t0, first.ref_columns["f_ee_x"], color="k", label="f_ee,x = −f_ee,y")
    force.set_ylabel("EE force [N]")
    for c in shown:
        o = runs[c]
        t = o.ref_columns["time"] - o.motion["t_m"]
        style = dict(color=COLORS[c], lw=1.3)
        if c != "nlc":
            est.plot(t, o.ref_columns["d_hat1"], ls="-", label=f"{c}: d_hat1 (cart 1)", **style)
            est.plot(t, o.ref_columns["d_hat2"], ls=":", label=f"{c}: d_hat2 (cart 2)", **style)
        err.plot(t, o.ref_columns["e_abs"] * 1e3, ls=STYLES[c], label=c, **style)
    est.set_ylabel("estimated force on the carts [N]")
    err.set_ylabel("e-abs [mm]")
    err.set_xlabel("t − t_m [s]")
    for ax in (force, est, err):
        _shade(ax, scenario)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, loc="best")
    err.set_xlim(t0[0], t0[-1])
    fig.suptitle(f"Disturbance observers, {TASK_TITLES[scenario]} (monolithic reference)")
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def drive_force_figure(study, path: Path) -> Path | None:
    """Peak drive force of every run (ideal and on the sensors) and u(t) of the combined task on the sensors."""
    runs = {(o.task.kind, o.task.scenario, o.task.controller): o for o in (*study.grid, *study.sensor_runs)}
    if not runs:
        return None
    scenarios = list(dict.fromkeys(o.task.scenario for o in study.grid))
    controllers = list(dict.fromkeys(o.task.controller for o in study.grid))
    combined = [runs[k] for k in runs if k[0] == "sensors" and k[1] == "combined"]
    plt = _pyplot()
    fig, axes = plt.subplots(2 if combined else 1, 1, figsize=(9, 7.5 if combined else 4), squeeze=False,
                             constrained_layout=True)
    bars = axes[0, 0]
    width = 0.8 / max(1, len(controllers))
    for j, c in enumerate(controllers):
        for kind, hatch, alpha in (("grid", "", 0.9), ("sensors", "//", 0.45)):
            peaks = [runs[(kind, s, c)].reference["u_peak"] if (kind, s, c) in runs else np.nan for s in scenarios]
            x = np.arange(len(scenarios)) + (j - (len(controllers) - 1) / 2) * width
            offset = -width / 4 if kind == "grid" else width / 4
            bars.bar(x + offset, peaks, width / 2, color=COLORS[c], alpha=alpha, hatch=hatch,
                     label=f"{c} ({'ideal' if kind == 'grid' else 'sensors'})")
            for xi, s in zip(x + offset, scenarios):  # the time at the limit, where there is any
                at_limit = runs[(kind, s, c)].reference.get("time_at_limit_s", 0.0) if (kind, s, c) in runs else 0.0
                if at_limit > 0:
                    bars.annotate(f"{at_limit * 1e3:.0f} ms", (xi, peaks[scenarios.index(s)]), xytext=(0, 2),
                                  textcoords="offset points", ha="center", va="bottom", fontsize=6, rotation=90)
    limit = next(iter(runs.values())).reference["u_max"]
    bars.axhline(limit, color="k", ls="--", lw=1, label=f"drive limit {limit:g} N")
    bars.set_ylim(0, 1.45 * limit)  # room for the labels and the legend above the limit
    bars.set_xticks(np.arange(len(scenarios)), scenarios)
    bars.set_ylabel("peak drive force [N] (label: time at the limit)")
    bars.legend(fontsize=7, ncol=4, loc="upper left")
    bars.grid(True, axis="y", alpha=0.3)
    bars.set_title("Peak drive force per run (monolithic reference): ideal measurement, and on the sensors")
    if combined:
        ax = axes[1, 0]
        for o in combined:
            t = o.ref_columns["time"] - o.motion["t_m"]
            c = o.task.controller
            ax.plot(t, o.ref_columns["u1"], color=COLORS[c], lw=0.9, ls="-", label=f"{c}: u1")
            ax.plot(t, o.ref_columns["u2"], color=COLORS[c], lw=0.9, ls=":", label=f"{c}: u2")
        ax.axhline(limit, color="k", ls="--", lw=1)
        ax.axhline(-limit, color="k", ls="--", lw=1)
        _shade(ax, "combined")
        ax.set_xlabel("t − t_m [s]")
        ax.set_ylabel("drive force [N]")
        ax.legend(fontsize=7, ncol=4, loc="lower left")
        ax.grid(True, alpha=0.3)
        ax.set_title("Drive forces, friction and EE force, on the sensors (monolithic reference)")
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


P_LABELS = {"s1": "force on cart 1 [N]", "s2": "force on cart 2 [N]", "qe1": "modal force on qe1 [N]"}


def _estimates(outcome) -> bool:
    return "Q_hat_s1" in outcome.disturbance


def disturbance_figure(scenario: str, outcomes, path: Path) -> Path | None:
    """The true disturbance on p = [s1, s2, qe1] and each observer's estimate of it (the references):
    a column with the exact state and, when the study ran it, one on the sensors."""
    columns = {}
    for o in outcomes:
        if o.task.scenario == scenario and o.disturbance is not None and o.task.kind in ("grid", "sensors"):
            columns.setdefault(o.task.kind, {})[o.task.controller] = o
    # the controllers with an observer: their runs carry its estimate (disturbance_estimate())
    columns = {kind: runs for kind, runs in columns.items() if any(_estimates(o) for o in runs.values())}
    if not columns:
        return None
    plt = _pyplot()
    kinds = [k for k in ("grid", "sensors") if k in columns]
    fig, axes = plt.subplots(3, len(kinds), figsize=(7 * len(kinds), 8.5), sharex=True, squeeze=False,
                             constrained_layout=True)
    for j, kind in enumerate(kinds):
        runs = columns[kind]
        shown = [c for c, o in runs.items() if _estimates(o)]
        first = runs[shown[0]]
        t0 = first.disturbance["time"] - first.motion["t_m"]
        for i, p in enumerate(("s1", "s2", "qe1")):
            ax = axes[i, j]
            _shade(ax, scenario)
            for c in shown:  # each run's own true disturbance (friction follows that run's carts), pale
                d = runs[c].disturbance
                t = d["time"] - runs[c].motion["t_m"]
                ax.plot(t, d[f"Q_{p}"], color=COLORS.get(c), lw=3.5, alpha=0.25, label=f"{c}: true")
                if f"Q_hat_{p}" in d:
                    ax.plot(t, d[f"Q_hat_{p}"], color=COLORS.get(c), lw=1.1, ls=STYLES.get(c, "-"),
                            label=f"{c}: estimate")
            if kind == "sensors" and p != "qe1" and "nlc" in runs and "d_est1" in runs["nlc"].disturbance:
                d = runs["nlc"].disturbance
                ax.plot(d["time"] - runs["nlc"].motion["t_m"], d[f"d_est{p[1]}"], color=COLORS["nlc"], lw=0.9,
                        ls=":", label="nlc: the state estimator's d")
            ax.set_ylabel(P_LABELS[p])
            ax.grid(True, alpha=0.3)
            if i == 0:
                ax.set_title("exact state (measurement = ideal)" if kind == "grid" else "on the sensors")
                ax.legend(fontsize=6, loc="best", ncol=2)
        axes[-1, j].set_xlabel("t − t_m [s]")
        axes[-1, j].set_xlim(t0[0], t0[-1])
    fig.suptitle(f"True disturbance on the independent coordinates and the observers' estimates, "
                 f"{TASK_TITLES[scenario]} (monolithic reference)")
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def write_figures(study, folder: Path, workers: int = 1) -> list[Path]:
    """Every figure of ``study`` into ``folder``, drawn on up to ``workers`` processes."""
    folder.mkdir(parents=True, exist_ok=True)
    by_scenario: dict[str, list] = {}
    for o in study.grid:
        by_scenario.setdefault(o.task.scenario, []).append(o)
    jobs: list[tuple] = []  # (figure function, its arguments), in the order the paths are listed
    for scenario, runs in by_scenario.items():
        e_no, s_no = PAPER_FIGURES[scenario]
        jobs.append((e_abs_figure, scenario, runs, folder / f"fig{e_no:02d}_e_abs_{scenario}.png"))
        jobs.append((strain_figure, scenario, runs, folder / f"fig{s_no:02d}_strain_{scenario}.png"))
    jobs.append((deviation_figure, by_scenario, folder / "cosim_deviation.png"))
    if "undisturbed" in by_scenario:
        jobs.append((deflection_figure, "undisturbed", by_scenario["undisturbed"], folder / "fl_deflection.png"))
    if "ee_force" in by_scenario:
        jobs.append((observer_figure, "ee_force", by_scenario["ee_force"], folder / "observers_ee_force.png"))
    jobs += [(disturbance_figure, s, [*study.grid, *study.sensor_runs], folder / f"disturbance_{s}.png")
             for s in ("friction", "ee_force", "combined") if s in by_scenario]
    jobs.append((lyapunov_figure, study.lyapunov_runs, folder / "lyapunov_initial_error.png"))
    jobs.append((drive_force_figure, study, folder / "drive_forces.png"))
    return [path for path in _draw(jobs, workers) if path is not None]


_JOBS: list[tuple] = []  # the jobs of the figures being drawn: forked processes inherit them, unpickled


def _draw_job(index: int):
    function, *arguments = _JOBS[index]
    return function(*arguments)


def _draw(jobs: list[tuple], workers: int) -> list:
    """Each job's result, in order; on forked processes when there are several workers (each figure is
    drawn whole in one process, so the files are those of a serial run)."""
    import multiprocessing

    global _JOBS
    if workers < 2 or len(jobs) < 2 or "fork" not in multiprocessing.get_all_start_methods():
        return [function(*arguments) for function, *arguments in jobs]
    from concurrent.futures import ProcessPoolExecutor
    from concurrent.futures.process import BrokenProcessPool

    _JOBS = jobs
    try:
        with ProcessPoolExecutor(min(workers, len(jobs)), mp_context=multiprocessing.get_context("fork")) as pool:
            return list(pool.map(_draw_job, range(len(jobs))))
    except BrokenProcessPool as exc:  # a crash in native code (matplotlib's, say) took a worker down
        raise UserError(f"drawing the figures: a worker process died ({exc})") from None
    finally:
        _JOBS = []
