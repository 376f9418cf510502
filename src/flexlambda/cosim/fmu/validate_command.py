"""``flexlambda validate [FILE.fmu | FILE.ssp | FILE.ssd | FILE.ssv | DIR ...]``: FMU and SSP checks.

Prints one line per finding and exits 1 when there is any; prints
"no problems" and exits 0 otherwise.
"""
from __future__ import annotations

import sys


def configure(parser) -> None:
    parser.add_argument("paths", nargs="*", default=["ssp"], metavar="PATH",
                        help="an .fmu, an .ssp archive, an .ssd or .ssv file, or a directory "
                             "(an SSP source directory, or one holding FMUs); default: ssp")


def run(args) -> int:
    from .checks import check_path

    findings = [finding for path in args.paths for finding in check_path(path)]
    for finding in findings:
        print(finding)
    if findings:
        print(f"{len(findings)} problem{'s' if len(findings) != 1 else ''}", file=sys.stderr)
        return 1
    print("no problems")
    return 0
