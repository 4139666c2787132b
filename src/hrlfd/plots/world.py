"""Evaluation paths of the continuous tasks in world (x, y): the Ant's torso, Meta-World's hand from above.

The MuJoCo arenas (:mod:`hrlfd.envs.ant_model`, :mod:`hrlfd.envs.ant_maze`) are imported only when drawn.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure

from hrlfd.plots.maze import mark_start_goal
from hrlfd.plots.rundir import load_pt, read_paths, run_label, to_numpy
from hrlfd.plots.save import save_figure

__all__ = ["plot_world_paths", "world_arena"]


def world_arena(recipe: str) -> tuple[tuple[Any, ...], tuple[float, float] | None, float]:
    """``(walls, evaluation goal, success radius)`` of a continuous task in world (x, y): the Ant Maze's U blocks,
    goal (0, 16) and radius 5; the Ant Gather's four walls; nothing for Meta-World (its goal varies per variation).
    Walls are :class:`hrlfd.envs.ant_model.WallBox` (centre ``pos``, half-sizes ``size``)."""
    if recipe == "ant_maze":
        from hrlfd.envs.ant_maze import ANT_MAZE_EVAL_GOAL, ANT_MAZE_SUCCESS_DISTANCE
        from hrlfd.envs.ant_model import maze_walls

        return maze_walls(), ANT_MAZE_EVAL_GOAL, ANT_MAZE_SUCCESS_DISTANCE
    if recipe == "ant_gather":
        from hrlfd.envs.ant_model import gather_walls

        return gather_walls(), None, 0.0
    return (), None, 0.0


def _segments(paths: np.ndarray, mask: np.ndarray) -> list[np.ndarray]:
    """Each episode's kept, finite steps as world (x, y) (the first two coordinates); one step is doubled
    into a zero-length segment."""
    segments = []
    for path, keep in zip(paths, mask):
        xy = path[keep][:, :2]
        xy = xy[np.isfinite(xy).all(-1)]
        if len(xy):
            segments.append(xy if len(xy) > 1 else np.repeat(xy, 2, axis=0))
    return segments


def plot_world_paths(run_dir: Path, data: dict[str, Any], recipe: str, out_path: str | Path) -> Path:
    """:func:`hrlfd.plots.plot_paths` for the continuous tasks: paths (N, T, D) and the demo's states drawn as
    their world (x, y), unjittered, over the arena of :func:`world_arena`; the start is the episodes' mean
    first point."""
    from matplotlib.patches import Circle, Rectangle

    paths, mask = read_paths(data, grid=False)
    walls, goal, radius = world_arena(recipe)
    fig = Figure(figsize=(6.4, 4.8), dpi=110, layout="constrained")
    ax = fig.add_subplot()
    for w in walls:
        corner = (w.pos[0] - w.size[0], w.pos[1] - w.size[1])
        ax.add_patch(Rectangle(corner, 2 * w.size[0], 2 * w.size[1], color="#404040", lw=0))
    segments = _segments(paths, mask)
    n = len(segments)
    if segments:
        alpha = float(np.clip(8.0 / n, 0.15, 0.8))
        ax.add_collection(LineCollection(segments, colors="tab:blue", linewidths=0.9, alpha=alpha))
        ax.plot([], [], color="tab:blue", lw=0.9, label=f"agent ({n} episodes)")
    demo = load_pt(run_dir / "demo.pt")
    if demo is not None and "states" in demo:
        states = to_numpy(demo["states"]).astype(np.float64)
        ax.plot(states[:, 0], states[:, 1], color="tab:red", lw=2.5, alpha=0.8, label="demonstration")
    start = np.mean([seg[0] for seg in segments], axis=0) if segments else None
    mark_start_goal(ax, start, goal)
    if goal is not None:
        ax.add_patch(
            Circle(goal, radius, fill=False, ls="--", color="goldenrod", label=f"success radius {radius:g}")
        )
    ax.autoscale_view()
    ax.set_aspect("equal", adjustable="datalim")  # the box keeps its size, so the legend beside it fits
    hand = recipe not in ("ant_maze", "ant_gather")
    ax.set_xlabel("hand x (m)" if hand else "x")
    ax.set_ylabel("hand y (m)" if hand else "y")
    ax.legend(fontsize="small", loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.set_title(f"Evaluation paths: {run_label(run_dir)} ({run_dir.name})")
    return save_figure(fig, out_path)
