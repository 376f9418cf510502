"""``flexlambda model``: the robot model's key data at the start pose.

Masses, mode count, the eigenfrequencies with both carts locked (reduced
model and the full FE model of the mechanism), the static EE deflection
under 1 N, q at x_start and the transmission zeros of the EE output.
"""
from __future__ import annotations

import json

import numpy as np

from ...cosim.errors import UserError
from ..model.linearize import ee_transmission_zeros, free_cart_eigenfrequencies, \
    locked_cart_eigenfrequencies, static_ee_deflection
from ..model.mechanism_fe import MechanismFE
from ..model.plant import equilibrium_state
from ..model.robot import RobotModel
from ..parameters import load_parameter_set


def configure(parser) -> None:
    parser.add_argument("--json", action="store_true", help="print the data as JSON")
    parser.add_argument("--modes", type=int, default=None, metavar="N",
                        help="elastic modes of the reduced model (default: the parameter set's n_modes)")
    parser.add_argument("--end", type=float, nargs=2, default=None, metavar=("X", "Y"),
                        help="the task's end point for the zeros [m] (default: x_ee_end, y_ee_end "
                             "of the controller's parameter set)")


def _end_point(args) -> tuple[float, float]:
    if args.end is not None:
        return tuple(args.end)
    values = load_parameter_set("controller")
    try:
        return float(values["x_ee_end"]), float(values["y_ee_end"])
    except KeyError as exc:
        raise UserError(f"the controller's parameter set has no {exc.args[0]} (give --end X Y)") from None


def _pairs(values) -> list[list[float]]:
    return [[float(v.real), float(v.imag)] for v in values]


def model_data(params: dict, n_modes: int | None, end: tuple[float, float]) -> dict:
    """Everything the command prints, as plain JSON-ready values."""
    try:
        model = RobotModel(params, n_modes=n_modes)
    except ValueError as exc:
        raise UserError(str(exc)) from None
    start = (float(params["x_ee_start"]), float(params["y_ee_start"]))
    try:
        x_start = equilibrium_state(model, *start)
        x_end = equilibrium_state(model, *end)
    except ValueError as exc:
        raise UserError(f"the task's end points are out of reach: {exc}") from None
    q_start, _ = model.expand(x_start)
    strip, link = model.strip, model.link
    masses = {"cart1": params["m_cart1"], "cart2": params["m_cart2"],
              "strip": strip.mass_per_length * strip.length, "mid_joint": strip.m_mid, "ee": strip.m_tip,
              "long_link": link.mass, "short_link": params["m_short"]}
    masses["total"] = masses["cart1"] + masses["cart2"] + masses["long_link"] + masses["short_link"]

    fe = MechanismFE(params, q_start)
    reduced_hz = locked_cart_eigenfrequencies(model, x_start)
    fe_hz = fe.eigenfrequencies(max(4, model.n))
    deflection = {axis: static_ee_deflection(model, x_start, force)
                  for axis, force in (("x", [1.0, 0.0]), ("y", [0.0, 1.0]))}
    fe_deflection = {axis: fe.static_ee_deflection(force)
                     for axis, force in (("x", [1.0, 0.0]), ("y", [0.0, 1.0]))}
    zeros_start = ee_transmission_zeros(model, x_start)
    zeros_end = ee_transmission_zeros(model, x_end)
    span, overhang = strip.xi_mid, strip.length - strip.xi_mid
    return {
        "n_modes": model.n,
        "n_elements": model.n_elements,
        "masses_kg": masses,
        "x_start": list(start),
        "x_end": list(end),
        "q_start": q_start.tolist(),
        "eigenfrequencies_hz": reduced_hz.tolist(),
        "fe_eigenfrequencies_hz": fe_hz.tolist(),
        "free_cart_eigenfrequencies_hz": free_cart_eigenfrequencies(model, x_start).tolist(),
        "static_deflection_m": {axis: float(np.linalg.norm(d)) for axis, d in deflection.items()},
        "static_deflection_vectors_m": {axis: d.tolist() for axis, d in deflection.items()},
        "fe_static_deflection_vectors_m": {axis: d.tolist() for axis, d in fe_deflection.items()},
        "beam_theory_compliance_m_per_n": overhang**2 * (span + overhang) / (3 * strip.EI),
        "ee_transmission_zeros": _pairs(zeros_start),
        "ee_transmission_zeros_x_end": _pairs(zeros_end),
        "minimum_phase": bool(np.all(zeros_start.real < 0) and np.all(zeros_end.real < 0)),
    }


def _format_zeros(pairs) -> str:
    return ", ".join(f"{re:.2f}" if abs(im) < 1e-9 else f"{re:.2f}{im:+.2f}j" for re, im in pairs)


def _table(data: dict) -> str:
    m = data["masses_kg"]
    vec = data["static_deflection_vectors_m"]
    hz = lambda values: ", ".join(f"{v:.4f}" for v in values)  # noqa: E731
    rows = [
        ("elastic modes / strip elements", f"{data['n_modes']} / {data['n_elements']}"),
        ("masses [kg]", f"carts {m['cart1']:g} + {m['cart2']:g}, long link {m['long_link']:.4f} "
                        f"(strip {m['strip']:.4f}, mid joint {m['mid_joint']:g}, EE {m['ee']:g}), "
                        f"short link {m['short_link']:g}, total {m['total']:.4f}"),
        ("x_start, x_end [m]", f"{data['x_start']}, {data['x_end']}"),
        ("q_start", "[" + ", ".join(f"{v:.6g}" for v in data["q_start"]) + "]"),
        ("carts locked, reduced [Hz]", hz(data["eigenfrequencies_hz"])),
        ("carts locked, full FE [Hz]", hz(data["fe_eigenfrequencies_hz"])),
        ("carts free, reduced [Hz]", hz(data["free_cart_eigenfrequencies_hz"])),
        ("EE deflection, 1 N in x [mm]", f"{1e3 * data['static_deflection_m']['x']:.4f}  "
                                         f"({1e3 * vec['x'][0]:+.4f}, {1e3 * vec['x'][1]:+.4f})"),
        ("EE deflection, 1 N in y [mm]", f"{1e3 * data['static_deflection_m']['y']:.4f}  "
                                         f"({1e3 * vec['y'][0]:+.4f}, {1e3 * vec['y'][1]:+.4f})"),
        ("beam theory, lateral [mm/N]", f"{1e3 * data['beam_theory_compliance_m_per_n']:.4f}"),
        ("EE zeros at x_start [rad/s]", _format_zeros(data["ee_transmission_zeros"])),
        ("EE zeros at x_end [rad/s]", _format_zeros(data["ee_transmission_zeros_x_end"])),
        ("EE output minimum phase", "yes" if data["minimum_phase"] else "no (right-half-plane zero)"),
    ]
    width = max(len(name) for name, _ in rows)
    return "\n".join(f"{name:<{width}}  {value}" for name, value in rows)


def run(args) -> int:
    if args.modes is not None and args.modes < 1:
        raise UserError(f"--modes must be at least 1, got {args.modes}")
    data = model_data(load_parameter_set("robot"), args.modes, _end_point(args))
    print(json.dumps(data, indent=2) if args.json else _table(data))
    return 0
