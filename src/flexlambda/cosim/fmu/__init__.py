"""FMU tooling: build good-citizen FMUs from pythonfmu sources, pack SSP archives, validate both.

- ``builder.build_fmu``: adapter source -> .fmu (bundled package, completed modelDescription)
- ``slave.StatefulSlave``: the base class for adapters (complete state, declarations)
- ``ssp_pack.pack_ssp``: SSD + FMUs + parameter sets -> .ssp
- ``checks`` / ``validate_command``: ``flexlambda validate``

Nothing is imported here on purpose: every FMU imports ``fmu.slave`` from its
bundled copy, in hosts that may lack lxml and the rest of the build tooling.
"""
