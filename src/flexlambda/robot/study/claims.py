"""The paper's claims (docs/results.md) and ours, each decided from the runs: HOLDS or FAILS with the figures.

The paper states its claims in words; the measures that decide them here:

- *millimetre range*: max e-abs below ``MM_RANGE`` (10 mm) for every one of the
  paper's controllers in every task.
- *settles faster*: settling time of |strain − strain_d| after the motion end
  (t − t_m > T) into a band of ``SETTLING_BAND`` (5 %) of the peak desired
  strain: the time after the motion end of the last sample outside the band
  (0 when none is, "not settled" when the last sample of the run is).
- *oscillates less*: the residual strain amplitude, half the peak-to-peak
  strain after the motion end (summary.json ``strain_residual``).
- *compensated quickly*: at each edge of the EE force step (t − t_m = 0.1 s and
  0.4 s), over the 0.3 s after it, the recovery time is when e-abs last exceeds
  half its peak in that window; quick means ≤ ``QUICK`` (0.1 s, a third of the
  step), and an error still above half its peak at the end of the window is
  not compensated.
- *Lyapunov*: eq. (6)/(16) promise a non-increasing V for the undisturbed loop;
  measured on runs started off the desired start as the largest rise of V over
  its running minimum, relative to V(0), with a tolerance of ``LYAPUNOV_TOL``.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .analysis import error_split

MM_RANGE = 10e-3          # [m]
SETTLING_BAND = 0.05      # of max |strain_d|
QUICK = 0.1               # [s]
EDGES = (0.1, 0.4)        # t - t_m of the step's onset and offset [s], eq. (20)
EDGE_WINDOW = 0.3         # [s]
LYAPUNOV_TOL = 0.01       # of V(0)
PAPER_CONTROLLERS = ("fl", "nlc", "nlc-dob")
DISTURBED = ("friction", "ee_force", "combined")
LOADED = ("ee_force", "combined")


@dataclass
class Claim:
    title: str
    holds: bool | None    # None: the runs needed were not in the study
    measure: str
    details: list[str] = field(default_factory=list)

    @property
    def verdict(self) -> str:
        return "NOT EVALUATED" if self.holds is None else ("HOLDS" if self.holds else "FAILS")


@dataclass
class Run:
    columns: dict
    summary: dict
    t_m: float
    T: float

    @property
    def t(self) -> np.ndarray:
        return np.asarray(self.columns["time"]) - self.t_m


def runs_of(outcomes, source: str = "reference") -> dict[tuple[str, str], Run]:
    """(scenario, controller) -> Run of the grid, from the reference or the co-simulation."""
    runs = {}
    for o in outcomes:
        if o.task.kind != "grid":
            continue
        columns, summary = ((o.ref_columns, o.reference) if source == "reference" else (o.cosim_columns, o.cosim))
        if columns is not None:
            runs[(o.task.scenario, o.task.controller)] = Run(columns, summary, o.motion["t_m"], o.motion["T"])
    return runs


# -- measures --------------------------------------------------------------------------------

def settling_time(run: Run, band: float) -> float:
    """Time after the motion end until |strain − strain_d| stays within ``band`` (inf: never)."""
    t = run.t
    after = t > run.T + 1e-12
    outside = np.abs(np.asarray(run.columns["strain"]) - run.columns["strain_d"])[after] > band
    if not outside.any():
        return 0.0
    last = np.flatnonzero(outside)[-1]
    if last == outside.size - 1:
        return float("inf")
    return float(t[after][last + 1] - run.T)


def recovery_time(run: Run, edge: float, window: float = EDGE_WINDOW) -> tuple[float, float]:
    """(recovery time, peak e-abs) after a force edge at t − t_m = ``edge``; inf: not back below half the peak."""
    t = run.t
    inside = (t >= edge - 1e-12) & (t <= edge + window + 1e-12)
    err = np.asarray(run.columns["e_abs"])[inside]
    peak = float(err.max())
    above = err > 0.5 * peak
    last = np.flatnonzero(above)[-1]
    if last == err.size - 1:
        return float("inf"), peak
    return float(t[inside][last + 1] - edge), peak


def lyapunov_rise(V: np.ndarray) -> tuple[float, int]:
    """(largest rise of V over its running minimum, its index)."""
    rise = V - np.minimum.accumulate(V)
    k = int(np.argmax(rise))
    return float(rise[k]), k


def _mm(value: float) -> str:
    return f"{value * 1e3:.3g} mm"


def _s(value: float) -> str:
    return "not settled" if value == float("inf") else f"{value * 1e3:.0f} ms"


# -- claims ----------------------------------------------------------------------------------

def millimetre_range(runs) -> Claim:
    claim = Claim("max e-abs in the millimetre range (paper, all tasks)", None,
                  f"max e-abs < {MM_RANGE * 1e3:g} mm for each of {', '.join(PAPER_CONTROLLERS)} in every task")
    verdicts = []
    for c in PAPER_CONTROLLERS + ("nlc-mdob", "lq-kf"):
        peaks = {s: r.summary["e_abs_max"] for (s, cc), r in runs.items() if cc == c}
        if not peaks:
            continue
        worst = max(peaks, key=peaks.get)
        ok = peaks[worst] < MM_RANGE
        if c in PAPER_CONTROLLERS:
            verdicts.append(ok)
        claim.details.append(f"{c}: worst {_mm(peaks[worst])} ({worst}) -> {'within' if ok else 'outside'} the range"
                             + ("" if c in PAPER_CONTROLLERS else " (ours, for reference)"))
    for (s, c), run in runs.items():
        if "x_ee_rigid" not in run.columns:
            continue
        cart, bend = error_split(run.columns)
        if c == "fl":
            claim.details.append(f"{s} / fl: the carts' part of the error (the rigid mechanism's EE at the measured "
                                 f"cart positions vs the path) ≤ {_mm(cart.max())}, the link's deflection at the EE "
                                 f"up to {_mm(bend.max())}")
        elif c == "nlc" and s == "undisturbed":
            claim.details.append(f"undisturbed / nlc: the flexible feedforward plans a deflection up to "
                                 f"{_mm(bend.max())} and moves the carts so that the rigid EE is up to "
                                 f"{_mm(cart.max())} off the path, the bent link putting the EE on it")
    claim.holds = all(verdicts) if len(verdicts) == len(PAPER_CONTROLLERS) else None
    return claim


def nlc_dob_smallest(runs, scenarios) -> Claim:
    claim = Claim("nlc-dob has the smallest max e-abs in every task among fl / nlc / nlc-dob (paper)", None,
                  "per task: max e-abs of nlc-dob < that of fl and of nlc")
    verdicts = []
    for s in scenarios:
        peaks = {c: runs[(s, c)].summary["e_abs_max"] for c in PAPER_CONTROLLERS if (s, c) in runs}
        if len(peaks) < len(PAPER_CONTROLLERS):
            continue
        ok = all(peaks["nlc-dob"] < v for c, v in peaks.items() if c != "nlc-dob")
        verdicts.append(ok)
        ranked = ", ".join(f"{c} {_mm(v)}" for c, v in sorted(peaks.items(), key=lambda kv: kv[1]))
        claim.details.append(f"{s}: {'holds' if ok else 'fails'} ({ranked})")
    claim.holds = all(verdicts) if verdicts else None
    return claim


def strain_settles(runs, scenarios) -> Claim:
    claim = Claim("nlc-dob's strain settles faster than nlc's (paper)", None,
                  f"settling time of |strain − strain_d| after the motion into ±{SETTLING_BAND:.0%} of the peak "
                  "desired strain; nlc-dob strictly faster than nlc in every task")
    verdicts = []
    for s in scenarios:
        if (s, "nlc") not in runs or (s, "nlc-dob") not in runs:
            continue
        band = SETTLING_BAND * float(np.max(np.abs(runs[(s, "nlc")].columns["strain_d"])))
        times = {c: settling_time(runs[(s, c)], band) for c in ("nlc", "nlc-dob", "nlc-mdob", "fl")
                 if (s, c) in runs}
        ok = times["nlc-dob"] < times["nlc"]
        verdicts.append(ok)
        claim.details.append(f"{s} (band ±{band * 1e6:.2g} µstrain): {'holds' if ok else 'fails'} ("
                             + ", ".join(f"{c} {_s(v)}" for c, v in times.items()) + ")")
    claim.holds = all(verdicts) if verdicts else None
    return claim


def strain_oscillates_less(runs, scenarios) -> Claim:
    claim = Claim("nlc-dob's strain oscillates less than fl's at the end (paper)", None,
                  "residual strain amplitude (half peak-to-peak after the motion) of nlc-dob < that of fl, "
                  "in every task")
    verdicts = []
    for s in scenarios:
        if (s, "fl") not in runs or (s, "nlc-dob") not in runs:
            continue
        amp = {c: runs[(s, c)].summary["strain_residual"] for c in ("fl", "nlc", "nlc-dob", "nlc-mdob")
               if (s, c) in runs}
        ok = amp["nlc-dob"] < amp["fl"]
        verdicts.append(ok)
        claim.details.append(f"{s}: {'holds' if ok else 'fails'} ("
                             + ", ".join(f"{c} ±{v * 1e6:.3g} µstrain" for c, v in amp.items()) + ")")
    claim.holds = all(verdicts) if verdicts else None
    return claim


def force_compensated(runs, scenarios) -> Claim:
    claim = Claim("the EE force is compensated quickly (paper, nlc-dob)", None,
                  f"at both edges of the force step: e-abs back below half its peak of the {EDGE_WINDOW:g} s "
                  f"after the edge within {QUICK * 1e3:.0f} ms, for nlc-dob in ee_force and combined")
    verdicts = []
    for s in scenarios:
        if s not in LOADED:
            continue
        for c in ("fl", "nlc", "nlc-dob", "nlc-mdob"):
            if (s, c) not in runs:
                continue
            parts, oks = [], []
            for edge, name in zip(EDGES, ("onset", "offset")):
                t_r, peak = recovery_time(runs[(s, c)], edge)
                oks.append(t_r <= QUICK)
                parts.append(f"{name}: peak {_mm(peak)}, "
                             + ("not compensated in the window" if t_r == float("inf") else f"back in {t_r * 1e3:.0f} ms"))
            if c == "nlc-dob":
                verdicts.append(all(oks))
            claim.details.append(f"{s} / {c}: {'quick' if all(oks) else 'not quick'} ({'; '.join(parts)})")
    claim.holds = all(verdicts) if verdicts else None
    return claim


def mdob_beats_dob(runs, scenarios) -> Claim:
    claim = Claim("nlc-mdob has a smaller max e-abs than nlc-dob in all three disturbed tasks, at most half of it "
                  "in ee_force and combined (ours)", None,
                  "max e-abs ratio nlc-mdob / nlc-dob < 1 in friction, ee_force, combined; ≤ 0.5 in ee_force and "
                  "combined")
    verdicts = []
    for s in scenarios:
        if s not in DISTURBED or (s, "nlc-mdob") not in runs or (s, "nlc-dob") not in runs:
            continue
        a, b = runs[(s, "nlc-mdob")].summary["e_abs_max"], runs[(s, "nlc-dob")].summary["e_abs_max"]
        limit = 0.5 if s in LOADED else 1.0
        ok = a / b <= limit if limit < 1 else a < b
        verdicts.append(ok)
        claim.details.append(f"{s}: {'holds' if ok else 'fails'} (nlc-mdob {_mm(a)}, nlc-dob {_mm(b)}, ratio "
                             f"{a / b:.3f}, needed {'≤' if limit < 1 else '<'} {limit:g})")
    claim.holds = all(verdicts) if verdicts else None
    return claim


def lyapunov_non_increasing(outcomes) -> Claim:
    claim = Claim("the Lyapunov function (6)/(16) is non-increasing where the theory says so", None,
                  f"undisturbed loop started {1:g} mm off the desired start (eq. 6 for nlc, eq. 16 for nlc-dob): "
                  f"largest rise of V over its running minimum ≤ {LYAPUNOV_TOL:.0%} of V(0)")
    verdicts = []
    for o in outcomes:
        if o.task.kind != "lyapunov":
            continue
        V = np.asarray(o.ref_columns["lyapunov"])
        t = np.asarray(o.ref_columns["time"]) - o.motion["t_m"]
        rise, k = lyapunov_rise(V)
        relative = rise / V[0]
        ok = relative <= LYAPUNOV_TOL
        verdicts.append(ok)
        claim.details.append(f"{o.task.controller}: {'holds' if ok else 'fails'} (V(0) {V[0]:.3g} -> V(end) "
                             f"{V[-1]:.3g}; largest rise {relative:.2%} of V(0), at t − t_m = {t[k]:.3f} s)")
    for o in outcomes:  # the grid: V(0) = 0, the theory gives V ≡ 0 undisturbed and only a bound otherwise
        if o.task.kind == "grid" and "lyapunov" in o.ref_columns:
            V = np.asarray(o.ref_columns["lyapunov"])
            if np.all(np.isnan(V)):
                continue
            claim.details.append(f"grid {o.task.scenario} / {o.task.controller}: V(0) = {V[0]:.2g}, max {np.nanmax(V):.3g}, "
                                 f"end {V[-1]:.3g}" + (" (theory: V ≡ 0)" if o.task.scenario == "undisturbed"
                                                       else " (theory: bounded only)"))
    claim.holds = all(verdicts) if verdicts else None
    return claim


def evaluate(outcomes, scenarios, source: str = "reference") -> list[Claim]:
    runs = runs_of(outcomes, source)
    claims = [millimetre_range(runs), nlc_dob_smallest(runs, scenarios), strain_settles(runs, scenarios),
              strain_oscillates_less(runs, scenarios), force_compensated(runs, scenarios),
              mdob_beats_dob(runs, scenarios)]
    if source == "reference":
        claims.append(lyapunov_non_increasing(outcomes))
    return claims
