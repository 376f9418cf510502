"""CURVE authentication: only the allowed masters drive a served component, and they are told clearly otherwise.

Everything runs on 127.0.0.1 (a server with keys may listen there too); the
refusal to listen beyond loopback without keys is checked on the command line,
where it happens before anything is bound.
"""
import time

import numpy as np
import pytest

from flexlambda.cosim.master.component import ComponentError
from flexlambda.cosim.master.run import cosimulate
from flexlambda.cosim.remote.client import LinkError, RemoteComponent
from flexlambda.cosim.remote.keys import generate, key_hex, load_public

from in_process import call_main

from flexlambda.cosim.command_line import main

from .conftest import run_cli, write_oscillator

TIMEOUT = 3.0


@pytest.fixture(scope="module")
def keys(tmp_path_factory):
    directory = tmp_path_factory.mktemp("keys")
    for name in ("server", "master", "intruder"):
        generate(directory, name)
    return directory


@pytest.fixture(scope="module")
def curve_server(c_fmu, module_servers, keys):
    """One server for the module: every test leaves it as it found it (sessions freed, refusals only)."""
    return module_servers.start("serve", str(c_fmu("Mass")), "--secret-key", str(keys / "server.key_secret"),
                                "--allow-client", str(keys / "master.key"))


def _refused(address, pattern):
    start = time.monotonic()
    with pytest.raises(LinkError, match=pattern) as refusal:
        component = RemoteComponent("mass", address, timeout=TIMEOUT)
        component.instantiate()
    assert time.monotonic() - start < TIMEOUT + 2.0
    assert "\n" not in str(refusal.value)


def test_the_server_announces_its_public_key(curve_server, keys):
    assert curve_server.address.endswith(f"?serverkey={key_hex(load_public(keys / 'server.key'))}")


def test_an_allowed_master_runs_and_gets_the_in_process_numbers(tmp_path, c_fmu, curve_server, keys, monkeypatch):
    monkeypatch.setenv("FLEXLAMBDA_CLIENT_KEY", str(keys / "master.key_secret"))
    mass, spring = c_fmu("Mass"), c_fmu("SpringDamper")
    (tmp_path / "local").mkdir(), (tmp_path / "remote").mkdir()
    local = cosimulate(write_oscillator(tmp_path / "local", str(mass), str(spring)), step=1e-3, stop=0.2)
    remote = cosimulate(write_oscillator(tmp_path / "remote", curve_server.address, str(spring)), step=1e-3,
                        stop=0.2)
    np.testing.assert_array_equal(remote.data, local.data)


def test_the_key_pair_and_the_server_key_can_come_from_files(curve_server, keys):
    base = curve_server.address.split("?")[0]
    component = RemoteComponent("mass", f"{base}?serverkey_file={keys / 'server.key'}"
                                        f"&clientkey={keys / 'master.key_secret'}", timeout=TIMEOUT)
    component.instantiate()
    component.free()


def test_a_master_without_keys_is_refused(curve_server):
    _refused(curve_server.address.split("?")[0], "the server wants CURVE keys")


def test_a_master_whose_key_is_not_allowed_is_refused(curve_server, keys):
    logged = len(curve_server.log_text())  # the shared server's log so far
    _refused(f"{curve_server.address}&clientkey={keys / 'intruder.key_secret'}", "refused this master's key")
    assert "refused a master whose public key is not allowed" in curve_server.log_text()[logged:]


def test_a_master_with_the_wrong_server_key_is_refused(curve_server, keys):
    intruder_hex = key_hex(load_public(keys / "intruder.key"))
    _refused(f"{curve_server.address.split('?')[0]}?serverkey={intruder_hex}&clientkey={keys / 'master.key_secret'}",
             "is serverkey the server's public key")


def test_the_run_command_refuses_in_one_line(tmp_path, c_fmu, curve_server):
    ssd = write_oscillator(tmp_path, curve_server.address.split("?")[0] + f"?timeout={TIMEOUT}",
                           str(c_fmu("SpringDamper")), stop=0.1)
    done, elapsed = run_cli("run", "--ssp", str(ssd), "--out", str(tmp_path / "out"))
    assert done.returncode != 0 and elapsed < 30
    assert len(done.stderr.strip().splitlines()) == 1 and "CURVE keys" in done.stderr, done.stderr
    assert "Traceback" not in done.stderr


@pytest.mark.parametrize("extra, words", [
    ([], "--allow-remote needs CURVE keys"),
    (["--secret-key", "{keys}/server.key_secret"], "--secret-key needs --allow-client"),
    (["--allow-client", "{keys}/master.key"], "--allow-client needs --secret-key"),
    (["--secret-key", "{keys}/server.key", "--allow-client", "{keys}/master.key"], "holds no secret key"),
    (["--secret-key", "{keys}/nothing.key_secret", "--allow-client", "{keys}/master.key"], "no such key file"),
    (["--secret-key", "{keys}", "--allow-client", "{keys}/master.key"], "a directory, not a key file"),
    (["--secret-key", "{keys}/server.key_secret", "--allow-client", "{empty}"], "no .key files"),
    (["--secret-key", "{keys}/server.key_secret", "--allow-client", "{garbage}"], "not a ZeroMQ certificate"),
])
def test_allow_remote_without_usable_keys_is_refused_in_one_line(tmp_path, capsys, c_fmu, keys, extra, words):
    (tmp_path / "empty").mkdir()
    (tmp_path / "garbage.key").write_text("public-key = 'nope'\n")
    extra = [e.format(keys=keys, empty=tmp_path / "empty", garbage=tmp_path / "garbage.key") for e in extra]
    done = call_main(capsys, main, "serve", str(c_fmu("Mass")), "--host", "0.0.0.0", "--port", "0", "--allow-remote",
                      *extra)
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and words in lines[0], done.stderr


@pytest.mark.parametrize("query, words", [
    ("?timeout=nan", "expected seconds"),
    ("?timeout=-1", "expected seconds"),
    ("?timeout=1e9", "expected seconds"),
    ("?step_timeout=inf", "expected seconds"),
    ("?timeout=soon", "not a number"),
    ("?timeout=1&timeout=2", "given twice"),
    ("?colour=red", "unknown option 'colour'"),
    ("?serverkey=abc", "64 hex digits"),
    ("?clientkey=/nowhere", "needs serverkey"),
    ("?serverkey=" + "00" * 32, "has no key pair"),
    ("?serverkey=" + "00" * 32 + "&clientkey=/nowhere.key_secret", "no such key file"),
    ("?serverkey=" + "00" * 32 + "&serverkey_file=/x", "not both"),
])
def test_bad_address_options_are_refused_in_one_line(query, words, monkeypatch):
    monkeypatch.delenv("FLEXLAMBDA_CLIENT_KEY", raising=False)
    with pytest.raises(ComponentError, match=words) as refusal:
        RemoteComponent("plant", "remote://127.0.0.1:5555" + query)
    assert not isinstance(refusal.value, LinkError) and "\n" not in str(refusal.value)


@pytest.mark.parametrize("address", ["remote://127.0.0.1:70000", "remote://127.0.0.1:0", "remote://127.0.0.1:x",
                                     "remote://127.0.0.1", "remote://:5555"])
def test_a_bad_port_or_host_is_refused(address):
    with pytest.raises(ComponentError, match="not a remote component address"):
        RemoteComponent("plant", address)


def test_keygen_writes_a_private_secret_and_refuses_to_overwrite(tmp_path, capsys):
    done = call_main(capsys, main, "keygen", str(tmp_path / "k"), "--name", "bench")
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "k" / "bench.key_secret").stat().st_mode & 0o077 == 0
    assert f"serverkey={key_hex(load_public(tmp_path / 'k' / 'bench.key'))}" in done.stdout
    again = call_main(capsys, main, "keygen", str(tmp_path / "k"), "--name", "bench")
    assert again.returncode == 2 and "exists already" in again.stderr
    assert len(again.stderr.strip().splitlines()) == 1
    bad = call_main(capsys, main, "keygen", str(tmp_path / "k"), "--name", "../evil")
    assert bad.returncode == 2 and "key name" in bad.stderr
