"""The closed loop against the hardware stand-in, in real time, beside the in-process run.

Starts `flexlambda hil-emulator` (the robot plant against the wall clock) on a
free loopback port, runs `flexlambda run --realtime` with the plant replaced by
it, and prints the lateness figures of the paced loop and the EE error next to
the same run with every FMU in-process. Run it on a quiet machine: it measures
the machine as much as the code.

    python bench/bench_hil.py [--scenario S] [--controller C] [--friction-inside] [--latency N] [--param C.V=X ...]

``--param`` goes to both runs, e.g. ``--controller lq-kf --param controller.measurement=sensors``:
the controller on the emulator's encoders and strain gauges. ``--latency N`` starts the emulator with
``--latency N`` (its drives apply a step's commands N cycles after it) and gives the controller of the
run against it ``actuation_delay`` = N ms; the in-process run is then the reference with its drives as
late (``flexlambda reference --drive-delay``), the loop the emulator stands for.
"""
import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FLEXLAMBDA = [sys.executable, "-m", "flexlambda.cli"]


def run(args: list[str], out: Path, command: str = "run") -> dict:
    """summary.json of the run (written also when the run fails: ``completed`` false, ``error``)."""
    done = subprocess.run([*FLEXLAMBDA, command, *args, "--out", str(out)], capture_output=True, text=True,
                          timeout=300)
    summary = out / "summary.json"
    if not summary.is_file():
        sys.exit(f"bench_hil: flexlambda run wrote no summary: {done.stderr.strip().splitlines()[-1:]}")
    return json.loads(summary.read_text())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="undisturbed")
    parser.add_argument("--controller", default="nlc-dob")
    parser.add_argument("--friction-inside", action="store_true",
                        help="LuGre inside the emulated drives (the system's friction component disabled)")
    parser.add_argument("--param", action="append", default=[], metavar="COMPONENT.VARIABLE=VALUE",
                        help="a parameter of both runs (repeatable)")
    parser.add_argument("--latency", type=int, default=0, metavar="N",
                        help="the emulator's fixed command latency [cycles], which the controller is told of")
    args = parser.parse_args()
    params = [*args.param, *([f"controller.actuation_delay={args.latency * 1e-3!r}"] if args.latency else [])]
    common = ["--scenario", args.scenario, "--controller", args.controller, "--step", "0.001", "--stop", "0.9",
              *(item for text in params for item in ("--param", text))]
    # With friction inside the drives the system's friction component is off; the
    # in-process run keeps it, so both see the same friction.
    hil_only = ["--param", "friction.enabled=false"] if args.friction_inside else []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        if args.latency:  # drives as late as the emulator's: the reference's
            local = run([*common, "--drive-delay", repr(args.latency * 1e-3)], tmp / "in_process", "reference")
        else:
            local = run(common, tmp / "in_process")
        emulator = subprocess.Popen([*FLEXLAMBDA, "hil-emulator", "--port", "0", "--once",
                                     *(["--friction"] if args.friction_inside else []),
                                     *(["--latency", str(args.latency)] if args.latency else [])],
                                    stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            address = emulator.stdout.readline().split()[-1]  # the first line names the address
            remote = address if address.startswith("remote://") else f"remote://{address}"
            hil = run([*common, *hil_only, "--replace", f"plant={remote}", "--realtime"], tmp / "hil")
        finally:
            emulator.kill()
            emulator.wait(timeout=10)
    rt = hil["realtime"]
    print(f"{args.scenario} x {args.controller}, 1 ms, plant = hil-emulator"
          + (" with friction inside" if args.friction_inside else "") + "".join(f", {p}" for p in params))
    print(f"  real-time factor of the loop   {hil['real_time_factor']:.3f}")
    print(f"  lateness mean / p99 / max      {rt['lateness_mean_s'] * 1e3:.3f} / {rt['lateness_p99_s'] * 1e3:.3f} / "
          f"{rt['lateness_max_s'] * 1e3:.3f} ms")
    print(f"  missed deadlines               {rt['missed_deadlines']} of {rt['paced_steps']} "
          f"(start-up overrun {rt.get('startup_overrun_s', 0.0) * 1e3:.2f} ms, not counted)")
    if not hil.get("completed", True):
        print(f"  the run against the emulator failed: {hil.get('error')}")
    print(f"  max e-abs against the emulator {hil['e_abs_max'] * 1e3:.4f} mm")
    print(f"  max e-abs in-process           {local['e_abs_max'] * 1e3:.4f} mm")


if __name__ == "__main__":
    main()
