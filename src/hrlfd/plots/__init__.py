"""Figures from training run directories: learning curves with bootstrap intervals, Maze heatmaps, paths.

A run directory holds ``config.yaml`` (``recipe``, ``algo``, ``seed``, ``demo``), ``metrics.csv`` (one row per
evaluation: ``frames``, ``wall_s``, ``eval_reward``, ``eval_success``, ...) and optionally ``eval_paths.pt`` (the
final evaluation's paths: Maze cells, or the continuous tasks' goal-space coordinates), ``demo.pt`` (the
demonstration, key ``"states"``) and, for the Maze, ``visits.pt`` (visitation counts at 0/50/100% of training).

Learning curves show, per group of seeds, the interquartile mean (IQM: the mean of the middle 50% of runs) at
each point of a common frame grid, with a 95% stratified-bootstrap percentile interval drawn by ``rliable``
(:func:`iqm_interval`), which stays within the seeds' range.

Every figure is a :class:`matplotlib.figure.Figure` rendered by the Agg canvas: pyplot is never imported, so
nothing needs a display, no global figure state is kept and plotting from a training process leaks nothing.
:mod:`hrlfd.envs.maze` (which pulls in TorchRL) is imported only by the Maze figures, the MuJoCo arenas only by
the Ant paths, ``rliable`` only by curves of more than one seed.

Modules: :mod:`~hrlfd.plots.rundir` (reading run directories and metrics CSV files),
:mod:`~hrlfd.plots.intervals` (IQM and its interval), :mod:`~hrlfd.plots.curves` (learning curves, from run
directories or from curves given directly), :mod:`~hrlfd.plots.maze` (Maze heatmaps and paths),
:mod:`~hrlfd.plots.world` (Ant and Meta-World paths), :mod:`~hrlfd.plots.figures` (all figures of a set of
runs), :mod:`~hrlfd.plots.save` (writing PNGs).
"""

from hrlfd.plots.curves import REWARD_THRESHOLDS, plot_curve_groups, plot_learning_curves, plot_single_curve
from hrlfd.plots.figures import plot_paths, plot_run_figures, plot_runs
from hrlfd.plots.intervals import BOOTSTRAP_REPS, BOOTSTRAP_SEED, interval_note, iqm, iqm_interval
from hrlfd.plots.maze import mark_start_goal, maze_start_goal, plot_heatmaps, style_maze_axes
from hrlfd.plots.rundir import group_runs, read_metrics, read_metrics_csv, run_label
from hrlfd.plots.save import save_figure
from hrlfd.plots.world import world_arena

__all__ = [
    "BOOTSTRAP_REPS",
    "BOOTSTRAP_SEED",
    "REWARD_THRESHOLDS",
    "group_runs",
    "interval_note",
    "iqm",
    "iqm_interval",
    "mark_start_goal",
    "maze_start_goal",
    "plot_curve_groups",
    "plot_heatmaps",
    "plot_learning_curves",
    "plot_paths",
    "plot_run_figures",
    "plot_runs",
    "plot_single_curve",
    "read_metrics",
    "read_metrics_csv",
    "run_label",
    "save_figure",
    "style_maze_axes",
    "world_arena",
]
