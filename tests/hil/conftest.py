"""Fixtures for the remote-component tests: servers in child processes that never outlive a test.

Every server listens on 127.0.0.1 with ``--port 0`` and announces the port it
got on its first stdout line, so no port is guessed and none is left behind.
"""
import importlib.util
import os
import select
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parents[1]


def _cosim_fixtures():
    # The C test FMUs and their builder belong to the master's tests; reuse them.
    spec = importlib.util.spec_from_file_location("_cosim_conftest", TESTS / "cosim" / "conftest.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="session")
def c_fmu(request):
    return _cosim_fixtures().CFMUs(Path(request.config.cache.mkdir("flexlambda_c_fmus")))


class Server:
    def __init__(self, process: subprocess.Popen, address: str, log: Path):
        self.process, self.address, self.log = process, address, log

    def log_text(self) -> str:
        return self.log.read_text()

    def signal(self, sig) -> None:
        self.process.send_signal(sig)


class Servers:
    """Starts ``flexlambda serve`` / ``hil-emulator`` children and kills them all at the end."""

    def __init__(self, tmp_path: Path):
        self.tmp_path = tmp_path
        self.started: list[subprocess.Popen] = []

    def start(self, *args: str) -> Server:
        log = self.tmp_path / f"server{len(self.started)}.log"
        process = subprocess.Popen([sys.executable, "-m", "flexlambda.cli", *args, "--port", "0"],
                                   stdout=subprocess.PIPE, stderr=log.open("w"), text=True)
        self.started.append(process)
        ready, _, _ = select.select([process.stdout], [], [], 30.0)
        line = process.stdout.readline().strip() if ready else ""
        if not line.startswith("remote://127.0.0.1:"):
            raise RuntimeError(f"the server did not start: {line!r} {log.read_text()}")
        return Server(process, line, log)

    def close(self) -> None:
        for process in self.started:
            if process.poll() is None:
                try:
                    process.send_signal(signal.SIGCONT)  # a stopped child cannot die otherwise
                    process.kill()
                except ProcessLookupError:
                    pass
            process.wait(timeout=10)
            process.stdout.close()


@pytest.fixture
def servers(tmp_path):
    pool = Servers(tmp_path)
    yield pool
    pool.close()


HEADER = ('<ssd:SystemStructureDescription xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
          'xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" version="1.0" name="oscillator">')


def write_oscillator(directory: Path, mass: str, spring: str, stop: float = 2.0) -> Path:
    """A mass on a damped spring, from the C test FMUs (or their remote addresses)."""
    ssd = directory / "SystemStructure.ssd"
    ssd.write_text(HEADER + f"""
  <ssd:System name="oscillator">
    <ssd:Elements>
      <ssd:Component name="mass" source="{mass}">
        <ssd:Connectors>
          <ssd:Connector name="F" kind="input"><ssc:Real unit="N"/></ssd:Connector>
          <ssd:Connector name="x" kind="output"><ssc:Real unit="m"/></ssd:Connector>
          <ssd:Connector name="v" kind="output"><ssc:Real unit="m/s"/></ssd:Connector>
        </ssd:Connectors>
        <ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>
          <ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"
                            version="1.0" name="mass">
            <ssv:Parameters>
              <ssv:Parameter name="m"><ssv:Real value="2"/></ssv:Parameter>
              <ssv:Parameter name="x0"><ssv:Real value="0.1"/></ssv:Parameter>
            </ssv:Parameters>
          </ssv:ParameterSet>
        </ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>
      </ssd:Component>
      <ssd:Component name="spring" source="{spring}">
        <ssd:Connectors>
          <ssd:Connector name="x1" kind="input"><ssc:Real unit="m"/></ssd:Connector>
          <ssd:Connector name="v1" kind="input"><ssc:Real unit="m/s"/></ssd:Connector>
          <ssd:Connector name="F1" kind="output"><ssc:Real unit="N"/></ssd:Connector>
        </ssd:Connectors>
        <ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>
          <ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"
                            version="1.0" name="spring">
            <ssv:Parameters>
              <ssv:Parameter name="k"><ssv:Real value="50"/></ssv:Parameter>
              <ssv:Parameter name="d"><ssv:Real value="0.5"/></ssv:Parameter>
            </ssv:Parameters>
          </ssv:ParameterSet>
        </ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>
      </ssd:Component>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="mass" startConnector="x" endElement="spring" endConnector="x1"/>
      <ssd:Connection startElement="mass" startConnector="v" endElement="spring" endConnector="v1"/>
      <ssd:Connection startElement="spring" startConnector="F1" endElement="mass" endConnector="F"/>
    </ssd:Connections>
  </ssd:System>
  <ssd:DefaultExperiment startTime="0" stopTime="{stop}"/>
</ssd:SystemStructureDescription>
""")
    return ssd


def run_cli(*args: str, timeout: float = 60.0) -> tuple[subprocess.CompletedProcess, float]:
    start = time.monotonic()
    done = subprocess.run([sys.executable, "-m", "flexlambda.cli", *args], capture_output=True, text=True,
                          timeout=timeout, env={**os.environ, "PYTHONUNBUFFERED": "1"})
    return done, time.monotonic() - start
