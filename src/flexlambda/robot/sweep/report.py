"""The summary of a finished sweep: DIR/summary.md and DIR/figures/*.png.

Per controller: the median, the 95th percentile and the worst of the maximum
tracking error and of the residual strain over the runs that finished; with
several controllers on the same parameter points, a paired comparison
(which controller is better on the same point); the worst case with the
``flexlambda run`` command that repeats it; the failures with their reasons.
Figures: each metric against each varied parameter, one series per
controller, and the distribution of the maximum error.
"""
from __future__ import annotations

import math
from collections import Counter
from pathlib import Path

import numpy as np

# metric -> (heading, scale to the unit shown, unit)
SHOWN = {"e_abs_max": ("max e_abs", 1e3, "mm"), "strain_residual": ("residual strain", 1e6, "µstrain")}
# the quantity a robot parameter is, for the figures' axes (others show their name alone)
QUANTITIES = {"m_ee": "EE mass", "Fc": "Coulomb friction force", "Fs": "static friction force",
              "sigma2": "viscous friction coefficient", "sigma0": "bristle stiffness", "sigma1": "bristle damping",
              "vs": "Stribeck velocity", "A_step": "EE force step amplitude", "A_sin": "EE force sine amplitude",
              "omega": "EE force sine frequency", "m_cart1": "cart 1 mass", "m_cart2": "cart 2 mass",
              "m_mid": "mid-joint mass", "m_short": "short link mass", "E": "Young's modulus", "zeta": "modal damping ratio"}


def axis_label(name: str, unit: str | None) -> str:
    """'EE mass, plant.m_ee [kg]': the quantity (where known), the parameter, its unit ([1] if none)."""
    quantity = QUANTITIES.get(name.partition(".")[2])
    unit = (unit or "1").replace(".", "·")  # SSP writes N.s/m
    return f"{quantity + ', ' if quantity else ''}{name} [{unit}]"


def _label(controller) -> str:
    return controller if controller else "(system default)"


def _finite(rows, metric) -> np.ndarray:
    values = np.array([row[metric] for row in rows if row["status"] == "ok"], dtype=float)
    return values[np.isfinite(values)]


def _stats(values: np.ndarray, scale: float) -> list[str]:
    if not values.size:
        return ["–", "–", "–"]
    return [f"{scale * v:.4g}" for v in (np.median(values), np.percentile(values, 95), values.max())]


def _by_controller(rows) -> dict:
    groups: dict = {}
    for row in rows:
        groups.setdefault(row["controller"], []).append(row)
    return groups


def _paired(groups: dict, metric: str) -> list[str]:
    """One line per pair of controllers: on how many shared points the first is better."""
    lines = []
    names = list(groups)
    for i, first in enumerate(names):
        for second in names[i + 1:]:
            a = {row["sample"]: row[metric] for row in groups[first] if row["status"] == "ok"}
            b = {row["sample"]: row[metric] for row in groups[second] if row["status"] == "ok"}
            shared = [s for s in a if s in b and math.isfinite(a[s]) and math.isfinite(b[s])]
            if not shared:
                continue
            ratios = np.array([b[s] / a[s] for s in shared if a[s] > 0])
            better = sum(b[s] < a[s] for s in shared)
            line = (f"- {_label(second)} has the lower {SHOWN[metric][0]} than {_label(first)} on "
                    f"{better} of {len(shared)} parameter points")
            if ratios.size:
                line += (f"; ratio {_label(second)}/{_label(first)}: median {np.median(ratios):.3g}, "
                         f"range {ratios.min():.3g} to {ratios.max():.3g}")
            lines.append(line + ".")
    return lines


def write_summary(path: str | Path, rows: list[dict], *, title: str, command: str, system: str,
                  parameters: list[tuple[str, float | None, str]], specs_by_id: dict,
                  figures: list[Path], show_ssp: bool = True) -> Path:
    """``parameters``: (name, nominal value, how it varies) of every varied parameter."""
    path = Path(path)
    groups = _by_controller(rows)
    status = Counter(row["status"] for row in rows)
    out = [f"# {title}", "", f"Regenerate: `{command}`", "", f"System: `{system}`", "",
           "One row per run in `runs.csv`.", "",
           f"{len(rows)} runs: {status.get('ok', 0)} finished, {status.get('failed', 0)} failed.", "",
           "## Varied parameters", "", "| parameter | nominal | varied as | min | max |", "|---|---|---|---|---|"]
    for name, nominal, how in parameters:
        values = [row[name] for row in rows if name in row]
        out.append(f"| `{name}` | {'–' if nominal is None else f'{nominal:g}'} | {how} | "
                   f"{min(values):.4g} | {max(values):.4g} |")
    out += ["", "## Per controller", "",
            "Over the runs that finished; percentiles by linear interpolation.", "",
            "| controller | runs | failed | max e_abs median [mm] | 95th pct | worst | "
            "residual strain median [µstrain] | 95th pct | worst |",
            "|---|---|---|---|---|---|---|---|---|"]
    for controller, group in groups.items():
        failed = sum(row["status"] != "ok" for row in group)
        cells = [_label(controller), str(len(group)), str(failed),
                 *_stats(_finite(group, "e_abs_max"), 1e3), *_stats(_finite(group, "strain_residual"), 1e6)]
        out.append("| " + " | ".join(cells) + " |")
    paired = _paired(groups, "e_abs_max") + _paired(groups, "strain_residual")
    if paired:
        out += ["", "## Paired comparison (same parameter points)", "", *paired]
    out += ["", "## Worst case per controller (max e_abs)", ""]
    for controller, group in groups.items():
        ok = [row for row in group if row["status"] == "ok" and math.isfinite(row["e_abs_max"])]
        if not ok:
            out.append(f"- {_label(controller)}: no finished run")
            continue
        worst = max(ok, key=lambda row: row["e_abs_max"])
        point = ", ".join(f"{name} = {worst[name]:.4g}" for name, _, _ in parameters)
        out += [f"- {_label(controller)}: {1e3 * worst['e_abs_max']:.4g} mm at {point}; repeat it alone with",
                "", f"  `{specs_by_id[worst['run_id']].run_command(show_ssp)}`", ""]
    failures = [row for row in rows if row["status"] != "ok"]
    if failures:
        out += ["## Failed runs", "", "| run | controller | reason |", "|---|---|---|"]
        for row in failures[:50]:
            out.append(f"| {row['run_id']} | {_label(row['controller'])} | {row['reason'].replace('|', '/')} |")
        if len(failures) > 50:
            out.append(f"| ... | | and {len(failures) - 50} more (runs.csv) |")
        out.append("")
    if figures:
        out += ["## Figures", ""]
        out += [f"![{figure.stem}](figures/{figure.name})" for figure in figures]
        out.append("")
    path.write_text("\n".join(out) + "\n", encoding="utf-8")
    return path


def _log_if_wide(ax, values, axis: str = "y") -> None:
    """A log scale when the values span more than a decade (a few outliers would flatten the rest)."""
    values = np.array([v for v in values if math.isfinite(v)], dtype=float)
    if values.size and values.min() > 0 and values.max() / values.min() > 10:
        (ax.set_yscale if axis == "y" else ax.set_xscale)("log")


def write_figures(folder: str | Path, rows: list[dict], parameter_names: list[str],
                  units: dict[str, str | None] | None = None) -> list[Path]:
    """One figure per varied parameter (each metric against it), and the distribution of max e_abs.
    ``units``: each parameter's unit (SystemInfo.unit), for its axis."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.transforms import blended_transform_factory

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    groups = _by_controller(rows)
    written = []
    markers = "os^vD<>"
    for name in parameter_names:
        fig, axes = plt.subplots(1, len(SHOWN), figsize=(10, 3.8), constrained_layout=True)
        for ax, (metric, (heading, scale, unit)) in zip(axes, SHOWN.items()):
            for k, (controller, group) in enumerate(groups.items()):
                ok = [row for row in group if row["status"] == "ok" and math.isfinite(row[metric])]
                ax.scatter([row[name] for row in ok], [scale * row[metric] for row in ok], s=18, alpha=0.75,
                           marker=markers[k % len(markers)], label=_label(controller))
                failed = [row[name] for row in group if row["status"] != "ok"]
                if failed:  # at the foot of the axes: a failed run has no value
                    ax.plot(failed, [0.03] * len(failed), "x", color="red", label=f"{_label(controller)} failed",
                            transform=blended_transform_factory(ax.transData, ax.transAxes))
            _log_if_wide(ax, [scale * row[metric] for row in rows if row["status"] == "ok"])
            ax.set_xlabel(axis_label(name, (units or {}).get(name)))
            ax.set_ylabel(f"{heading} [{unit}]")
            ax.grid(True, alpha=0.3)
        axes[0].legend(fontsize=8)
        target = folder / f"{name}.png"
        fig.savefig(target, dpi=110)
        plt.close(fig)
        written.append(target)
    fig, ax = plt.subplots(figsize=(5.5, 3.8), constrained_layout=True)
    for controller, group in groups.items():
        values = np.sort(_finite(group, "e_abs_max")) * 1e3
        if values.size:
            ax.step(values, np.arange(1, values.size + 1) / values.size, where="post", label=_label(controller))
    _log_if_wide(ax, [1e3 * row["e_abs_max"] for row in rows if row["status"] == "ok"], axis="x")
    ax.set_xlabel("max e_abs [mm]")
    ax.set_ylabel("fraction of runs with max e_abs ≤ x [1]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    target = folder / "e_abs_max_distribution.png"
    fig.savefig(target, dpi=110)
    plt.close(fig)
    written.append(target)
    return written
