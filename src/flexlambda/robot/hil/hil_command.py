"""``flexlambda hil-emulator --port P``: a real-time stand-in for the robot hardware.

The robot plant (model/plant.py) runs against the wall clock behind the
LambdaRobot connectors, served over the remote protocol, so a master reaches
it as ``remote://HOST:PORT`` exactly as it would reach a real robot behind a
real-time target. See ``flexlambda.cosim.remote.emulator`` for the semantics (plant time tied
to wall time, inputs held, do_step waits for the plant, faults and watchdog).

With ``--friction`` the drives have LuGre friction inside (parameters from
the project's ``friction.ssv``), as real drives do: the ``F_fric`` inputs are
then ignored, and the system's ``friction`` component should be disabled
(``--param friction.enabled=false``).

Limits latch a fault that the master turns into a safe stop: by default
|u| ≤ 300 N on each drive, |F_fric| ≤ 300 N, |f_ee| ≤ 100 N on each axis and
each cart within its rail; ``--limit NAME:LOW:HIGH`` sets or replaces one (on
any input or output). Every force input must keep a limit; a fault holds
them all at zero.
"""
from __future__ import annotations

import argparse
import math
import sys
from typing import Any, Mapping

from ...cosim.errors import UserError
from ...cosim.remote.emulator import MASS_LIMITS, MASS_PLANT, MAX_LATENCY, HilEmulator, Limit, PlantSpec
from ...cosim.remote.serve_command import add_server_options, check_seconds, serve, start_server

DEFAULT_LIMITS = ("u1:-300:300", "u2:-300:300", "F_fric1:-300:300", "F_fric2:-300:300",
                  "f_ee_x:-100:100", "f_ee_y:-100:100", "s1:-1.2:0.8", "s2:-1.2:0.8")
MIN_PERIOD = 1e-5  # s; a faster plant loop than this machine can keep is a typo
ROBOT_INPUTS = {"u1": "N", "u2": "N", "F_fric1": "N", "F_fric2": "N", "f_ee_x": "N", "f_ee_y": "N"}


class RobotHardware:
    """The robot plant with optional drive friction, as the emulator steps it."""

    def __init__(self, parameters: Mapping[str, Any], friction):
        from ..model.plant import Plant, start_state
        from ..model.robot import RobotModel
        from ..model.sensors import CHANNELS, SensorModel

        self.model = RobotModel(dict(parameters))
        self.sensors = SensorModel(parameters)  # the encoders and strain gauges, as the plant FMU's
        self.sensor_names = [name for name, _ in CHANNELS]
        x0 = start_state(self.model, parameters)
        # the Runge-Kutta substep inside each plant step, as the LambdaRobot FMU's parameter of that name
        self.plant = Plant(self.model, x0, internal_step=float(parameters["internal_step"]))
        self.friction = friction
        self.n = self.model.n

    def advance(self, h: float, inputs: Mapping[str, float]) -> None:
        v = self.plant.qd[:2]
        if self.friction is not None:  # velocity held over the step, as the friction FMU sees it
            f_fric, _ = self.friction.step(v, h)
        else:
            f_fric = (inputs["F_fric1"], inputs["F_fric2"])
        self.plant.advance(h, (inputs["u1"] + f_fric[0], inputs["u2"] + f_fric[1]),
                           (inputs["f_ee_x"], inputs["f_ee_y"]))

    def outputs(self) -> dict[str, float]:
        q, qd, p = self.plant.q, self.plant.qd, self.plant
        out = {"s1": q[0], "s2": q[1], "alpha1": q[2], "alpha2": q[3]}
        out.update((f"qe{i + 1}", q[4 + i]) for i in range(self.n))
        out.update(v1=qd[0], v2=qd[1], dalpha1=qd[2], dalpha2=qd[3])
        out.update((f"dqe{i + 1}", qd[4 + i]) for i in range(self.n))
        out.update(x_ee=p.r_ee[0], y_ee=p.r_ee[1], strain=p.strain)
        out.update(zip(self.sensor_names, self.sensors.read(p.time, q, qd)))
        return {k: float(v) for k, v in out.items()}


def robot_spec(friction: bool) -> PlantSpec:
    """The LambdaRobot connectors and parameters (defaults from the project's robot.ssv and sensors.ssv)."""
    from ..model.friction import LuGre, LuGreParameters
    from ..model.sensors import CHANNELS
    from ..parameters import load_parameter_set, project_ssp_dir
    from ...cosim.ssp import read_parameter_set

    defaults = {**load_parameter_set("robot"), **load_parameter_set("sensors")}
    n = int(defaults["n_modes"])
    lugre = LuGreParameters.from_mapping(load_parameter_set("friction")) if friction else None
    outputs = {"s1": "m", "s2": "m", "alpha1": "rad", "alpha2": "rad"}
    outputs.update((f"qe{i + 1}", "1") for i in range(n))
    outputs.update(v1="m/s", v2="m/s", dalpha1="rad/s", dalpha2="rad/s")
    outputs.update((f"dqe{i + 1}", "1/s") for i in range(n))
    outputs.update(x_ee="m", y_ee="m", strain="1")
    outputs.update(CHANNELS)

    def build(parameters: dict) -> RobotHardware:
        if int(parameters["n_modes"]) != n:  # the connectors are fixed when the emulator starts
            raise ValueError(f"this emulator was started with n_modes = {n}, not {parameters['n_modes']}")
        return RobotHardware(parameters, LuGre(lugre) if lugre is not None else None)

    declared = {**read_parameter_set(project_ssp_dir() / "robot.ssv"),
                **read_parameter_set(project_ssp_dir() / "sensors.ssv")}
    parameters = {name: (value, declared[name].unit if name in declared else None)
                  for name, value in defaults.items()}
    parameters["internal_step"] = (5e-4, "s")  # as the LambdaRobot FMU
    return PlantSpec(inputs=dict(ROBOT_INPUTS), outputs=outputs, parameters=parameters, build=build,
                     drive_inputs=("u1", "u2"), force_inputs=("F_fric1", "F_fric2", "f_ee_x", "f_ee_y"))


def parse_limit(text: str) -> Limit:
    name, *bounds = text.split(":")
    try:
        low, high = (float(b) for b in bounds)
    except ValueError:
        raise UserError(f"--limit {text!r}: expected NAME:LOW:HIGH with numbers") from None
    if not (math.isfinite(low) and math.isfinite(high)):
        raise UserError(f"--limit {text!r}: LOW and HIGH must be finite numbers")
    if not low <= high:
        raise UserError(f"--limit {text!r}: LOW must not exceed HIGH")
    return Limit(name, low, high)


def configure(parser: argparse.ArgumentParser) -> None:
    add_server_options(parser)
    parser.add_argument("--friction", action="store_true",
                        help="LuGre friction inside the drives (the F_fric inputs are then ignored)")
    parser.add_argument("--period", type=float, default=1e-3, metavar="S",
                        help="wall-clock period of the plant loop [s] (default 0.001)")
    parser.add_argument("--limit", action="append", default=[], metavar="NAME:LOW:HIGH",
                        help="a drive limit on an input or output; a violation latches a fault "
                             f"(defaults: {' '.join(DEFAULT_LIMITS)})")
    parser.add_argument("--no-default-limits", action="store_true", help="only the --limit ones")
    parser.add_argument("--latency", type=int, default=0, metavar="N",
                        help="the drives apply the commands sent with a step N cycles after it, whenever within "
                             "them they arrive (a fixed latency a controller can compute ahead for: its "
                             "actuation_delay = N periods; default 0: a command acts as soon as it arrives)")
    parser.add_argument("--watchdog", type=float, default=1.0, metavar="S",
                        help="fault when the master is silent for S seconds while running (0: off; default 1)")
    parser.add_argument("--plant", choices=("robot", "mass"), default="robot",
                        help="robot: the lambda robot; mass: a point mass (inputs u, F_ext; outputs x, v), "
                             "to try the machinery")


def run(args: argparse.Namespace) -> int:
    if not (math.isfinite(args.period) and MIN_PERIOD <= args.period <= 1.0):
        raise UserError(f"--period {args.period:g}: expected a plant step in [{MIN_PERIOD:g}, 1] s")
    check_seconds("--watchdog", args.watchdog, most=3600.0, zero=True)
    if not 0 <= args.latency <= MAX_LATENCY:
        raise UserError(f"--latency {args.latency}: expected a whole number of cycles in [0, {MAX_LATENCY}]")
    if args.plant == "robot":
        spec = robot_spec(args.friction)
        defaults = () if args.no_default_limits else DEFAULT_LIMITS
    else:
        if args.friction:
            raise UserError("--friction needs --plant robot")
        spec, defaults = MASS_PLANT, () if args.no_default_limits else MASS_LIMITS
    limits = {limit.name: limit for limit in map(parse_limit, (*defaults, *args.limit))}
    known = set(spec.inputs) | set(spec.outputs)
    unknown = sorted(set(limits) - known)
    if unknown:
        raise UserError(f"--limit on {', '.join(unknown)}: not an input or output of the {args.plant} plant")
    # Let the plant thread in promptly: the default 5 ms GIL switch interval is longer than a step.
    sys.setswitchinterval(1e-4)

    def factory() -> HilEmulator:
        return HilEmulator(spec, name=args.plant, period=args.period, limits=list(limits.values()),
                           watchdog=args.watchdog or None, latency=args.latency, log=sys.stderr)

    server = start_server(factory, args, describe_extra={"source": f"hil-emulator ({args.plant})",
                                                          "realtime": True})
    print(f"flexlambda hil-emulator: {args.plant} plant"
          + (" with drive friction" if args.friction else "")
          + f", plant loop {args.period * 1e3:g} ms, limits "
          + (", ".join(f"{l.name} in [{l.low:g}, {l.high:g}]" for l in limits.values()) or "none"),
          file=sys.stderr, flush=True)
    return serve(server)
