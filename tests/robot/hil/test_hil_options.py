"""``flexlambda hil-emulator``'s numeric options: finite and in range, or one line and exit 2 before it listens."""
import pytest
from in_process import call_main

from flexlambda.cli import main


def _refused(capsys, args, words):
    done = call_main(capsys, main, "hil-emulator", "--plant", "mass", *args)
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
def test_a_hil_emulator_option_out_of_range_is_refused(capsys, args, words):
    port = [] if "--port" in args else ["--port", "0"]
    _refused(capsys, [*port, *args], words)
