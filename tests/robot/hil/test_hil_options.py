"""``flexlambda hil-emulator``'s numeric options: finite and in range, or one line and exit 2 before it listens."""
import os
import subprocess
import sys

import pytest


def _refused(args, words):
    done = subprocess.run([sys.executable, "-m", "flexlambda.cli", "hil-emulator", "--plant", "mass", *args],
                          capture_output=True, text=True, timeout=60, env=dict(os.environ))
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2, done.stderr
    assert len(lines) == 1 and words in lines[0] and "Traceback" not in done.stderr, done.stderr
    assert done.stdout == ""  # it never announced an address


@pytest.mark.parametrize("args, words", [
    (["--period", "0"], "--period 0"),
    (["--period", "nan"], "--period nan"),
    (["--period", "1e-9"], "--period 1e-09"),
    (["--period", "10"], "--period 10"),
    (["--watchdog", "-1"], "--watchdog -1"),
    (["--watchdog", "inf"], "--watchdog inf"),
    (["--watchdog", "nan"], "--watchdog nan"),
    (["--limit", "u:nan:1"], "must be finite"),
    (["--limit", "u:-inf:inf"], "must be finite"),
    (["--limit", "u:2:1"], "LOW must not exceed HIGH"),
    (["--limit", "u:1"], "expected NAME:LOW:HIGH"),
    (["--limit", "bogus:0:1"], "not an input or output"),
    (["--port", "65536"], "is not a TCP port"),
])
def test_a_hil_emulator_option_out_of_range_is_refused(args, words):
    port = [] if "--port" in args else ["--port", "0"]
    _refused([*port, *args], words)
