"""Sweeps: a grid of trials on Ray Tune, each an ``hrlfd train`` run in its own directory, and their report."""

from hrlfd.sweep.driver import create_sweep, failed_trials, load_sweep, run_sweep
from hrlfd.sweep.grid import Trial, load_config_set, make_trials
from hrlfd.sweep.report import report

__all__ = [
    "Trial",
    "create_sweep",
    "failed_trials",
    "load_config_set",
    "load_sweep",
    "make_trials",
    "report",
    "run_sweep",
]
