"""Helpers for the remote-component tests: a hand-written oscillator SSD and the command line in a child.

The servers themselves come from the suite's ``servers`` fixture (tests/conftest.py).
"""
import os
import subprocess
import sys
import time
from pathlib import Path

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
    done = subprocess.run([sys.executable, "-m", "flexlambda.cosim", *args], capture_output=True, text=True,
                          timeout=timeout, env={**os.environ, "PYTHONUNBUFFERED": "1"})
    return done, time.monotonic() - start
