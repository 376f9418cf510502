"""Parameter studies of a co-simulated system on Dask (``flexlambda sweep``).

A sweep is a list of runs, each one full co-simulation (``cosim.run.cosimulate``)
with a set of parameter overrides: every combination of a grid, or N random
draws around the nominal values (Monte Carlo, reproducible from the seed).
Dask's distributed scheduler spreads them over worker processes, on this
machine (a LocalCluster) or on an existing cluster. Each finished run is
stored at once as one small JSON file, so a sweep that stops resumes where it
stopped; the end of a sweep writes the table, a Markdown summary and figures.

Modules: ``space`` (what varies and how), ``system_info`` (names, nominal
values and the digest of the system), ``runs`` (one run, executed in a
worker), ``store`` (finished runs on disk), ``engine`` (Dask), ``report``
(summary and figures), ``runner`` (the whole sweep as one call), ``command``
(the CLI).
"""
from .runner import SweepConfig, SweepOutcome, run_sweep

__all__ = ["SweepConfig", "SweepOutcome", "run_sweep"]
