"""Parameter studies of a co-simulated system (``flexlambda sweep``).

A sweep is a list of runs, each one full co-simulation (``cosim.run.cosimulate``)
with a set of parameter overrides: every combination of a grid, or N random
draws around the nominal values (Monte Carlo, reproducible from the seed).
They run on worker processes that keep the system's FMUs loaded from run to
run: on this machine (a pool of its own) or on an existing Dask cluster. Each finished run is
stored at once as one small JSON file, so a sweep that stops resumes where it
stopped; the end of a sweep writes the table, a Markdown summary and figures.

Modules: ``space`` (what varies and how), ``system_info`` (names, nominal
values and the digest of the system), ``runs`` (one run, executed in a
worker), ``pool`` (the local warm workers), ``store`` (finished runs on disk), ``engine`` (pool or
Dask, and the collect loop), ``report``
(summary and figures), ``runner`` (the whole sweep as one call), ``command``
(the CLI).
"""
from .runner import SweepConfig, SweepOutcome, run_sweep

__all__ = ["SweepConfig", "SweepOutcome", "run_sweep"]
