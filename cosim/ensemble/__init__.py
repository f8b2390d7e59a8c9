"""Ensembles of co-simulations on Dask: Monte Carlo robustness studies and design grids.

spec (the TOML format), sampling (every case drawn up front from one seed), worker (what a
worker process runs: shipped FMUs, pooled instances, one case), runner (the client on a
LocalCluster or a scheduler), results (cases.csv, summary.json), plots. docs/ensembles.md
describes the format and the built-in studies.
"""

from .runner import EnsembleRun, run_ensemble
from .spec import Spec, SpecError, load_spec, study_names

__all__ = ["EnsembleRun", "Spec", "SpecError", "load_spec", "run_ensemble", "study_names"]
