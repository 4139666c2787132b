"""All figures for a set of runs: learning curves, and per run its visitation heatmaps and evaluation paths."""

from __future__ import annotations

import warnings
from collections.abc import Iterable, Sequence
from pathlib import Path

from hrlfd.plots.curves import REWARD_THRESHOLDS, plot_learning_curves
from hrlfd.plots.maze import plot_heatmaps, plot_maze_paths
from hrlfd.plots.rundir import load_config, load_pt, unique_names

__all__ = ["plot_paths", "plot_run_figures", "plot_runs"]


def plot_paths(run_dir: str | Path, out_path: str | Path) -> Path | None:
    """The final evaluation's paths (thin, translucent, slightly jittered) over the demonstration (thick).

    Reads ``run_dir/eval_paths.pt`` and, if present, ``run_dir/demo.pt``; start and goal are marked. Maze runs are
    drawn on the grid; the other recipes in world (x, y) over their arena (:func:`world_arena`), unjittered.
    Returns None if eval_paths.pt is missing.
    """
    run_dir = Path(run_dir)
    data = load_pt(run_dir / "eval_paths.pt")
    if data is None:
        return None
    recipe = str(load_config(run_dir).get("recipe", "maze"))
    if recipe != "maze":
        from hrlfd.plots.world import plot_world_paths

        return plot_world_paths(run_dir, data, recipe, out_path)
    return plot_maze_paths(run_dir, data, out_path)


def plot_runs(
    run_dirs: Iterable[str | Path],
    out_dir: str | Path,
    threshold: float | None = None,
    by: Sequence[str] = (),
    metrics: Sequence[str] = (),
    log_y: bool = False,
) -> list[Path]:
    """All figures for a set of runs: ``curves.png`` (eval_reward), ``success.png`` (eval_success, when any run
    has it), and per run ``heatmaps_<name>.png`` / ``paths_<name>.png`` when visits.pt / eval_paths.pt exist.
    Each of ``metrics`` (other metrics.csv columns, e.g. ``loss_controller_critic``) gets ``<metric>.png``, on a
    log axis with ``log_y``; a requested metric that no run logged raises ValueError.

    ``threshold`` defaults to :data:`REWARD_THRESHOLDS` of the runs' recipe when they all share one.
    Returns the written paths. Figures that cannot be drawn are skipped with a warning.
    """
    run_dirs = [Path(d) for d in run_dirs]
    if not run_dirs:
        raise ValueError("plot_runs needs at least one run directory")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    if threshold is None:
        recipes = {load_config(d).get("recipe") for d in run_dirs}
        if len(recipes) == 1:
            threshold = REWARD_THRESHOLDS.get(str(next(iter(recipes))))
    written: list[Path] = []
    for metric, name, thr in (
        ("eval_reward", "curves.png", threshold),
        ("eval_success", "success.png", None),
    ):
        try:
            written.append(
                plot_learning_curves(run_dirs, out_dir / name, metric=metric, threshold=thr, by=by)
            )
        except (ValueError, FileNotFoundError) as e:
            warnings.warn(f"skipped {name}: {e}", stacklevel=2)
    for metric in metrics:
        written.append(
            plot_learning_curves(run_dirs, out_dir / f"{metric}.png", metric=metric, by=by, log_y=log_y)
        )
    written += plot_run_figures(run_dirs, out_dir, unique_names(run_dirs))
    return written


def plot_run_figures(
    run_dirs: Sequence[Path], out_dir: Path, names: Sequence[str] | None = None
) -> list[Path]:
    """Each run's visitation heatmaps and evaluation paths (``heatmaps_<name>.png``, ``paths_<name>.png``); a run
    that lacks what a figure needs is skipped with a warning."""
    written: list[Path] = []
    for d, name in zip(run_dirs, names or [Path(d).name for d in run_dirs]):
        for fn, prefix in ((plot_heatmaps, "heatmaps"), (plot_paths, "paths")):
            try:
                p = fn(d, Path(out_dir) / f"{prefix}_{name}.png")
            except (ValueError, KeyError, RuntimeError) as e:
                warnings.warn(f"skipped {prefix} of {d}: {e}", stacklevel=2)
                continue
            if p is not None:
                written.append(p)
    return written
