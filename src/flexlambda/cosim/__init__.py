"""The co-simulation core: runs any SSP system of FMUs, and knows no robot.

- ``ssp``: reading SSD/SSV/.ssp into schema-mirroring data classes, parameter values
- ``master``: components (local FMU), the system graph, coupling algorithms and step
  loops (one compiled), recording, real-time pacing, safe stop, the ``run`` command
- ``remote``: the remote-component protocol, its server and client, a real-time
  hardware stand-in, the ``serve`` command
- ``fmu``: FMU tooling: building FMUs from Python sources (their slave base class,
  bundling), validation, .ssp packing, the ``validate`` command
- ``pythonfmu_compat``: what pythonfmu's C wrapper needs from us, for the one version
  it was written for
- ``units``, ``errors``: the unit table and conversion; the one-line error type

Nothing here imports ``flexlambda.robot`` (an import-linter contract in
pyproject.toml checks it); the robot application builds on this package.
"""
