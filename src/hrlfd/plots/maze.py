"""Maze figures: visitation heatmaps and evaluation paths on the grid, with walls, start and goal.

The Maze's (row, col) cells are drawn as plot (x, y) = (col, row), row 0 at the top. :mod:`hrlfd.envs.maze`
(which pulls in TorchRL) is imported only when a figure needs it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.collections import LineCollection
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure

from hrlfd.plots.rundir import load_pt, read_paths, run_label, to_numpy
from hrlfd.plots.save import save_figure

__all__ = [
    "draw_walls",
    "mark_start_goal",
    "maze_start_goal",
    "plot_heatmaps",
    "plot_maze_paths",
    "style_maze_axes",
]


def draw_walls(ax: Axes, walls: np.ndarray) -> None:
    """Overlay the wall cells (``walls``, a boolean (H, W) grid) in dark grey."""
    cmap = ListedColormap(["#404040"])
    ax.imshow(
        np.ma.masked_where(~walls, np.ones(walls.shape)), cmap=cmap, vmin=0, vmax=1, interpolation="nearest"
    )


def maze_start_goal() -> tuple[tuple[int, int], tuple[int, int]]:
    """The Maze's start and goal as plot (x, y): its (row, col) cells are drawn as (col, row)."""
    from hrlfd.envs.maze import MAZE_GOAL, MAZE_START

    return (MAZE_START[1], MAZE_START[0]), (MAZE_GOAL[1], MAZE_GOAL[0])


def mark_start_goal(ax: Axes, start: Sequence[float] | None, goal: Sequence[float] | None) -> None:
    """Start (green dot) and goal (gold star) markers at (x, y), labelled for the legend; either may be None
    (not drawn)."""
    if start is not None:
        ax.plot(*start, marker="o", ms=9, color="tab:green", mec="k", ls="", label="start")
    if goal is not None:
        ax.plot(*goal, marker="*", ms=14, color="gold", mec="k", ls="", label="goal")


def style_maze_axes(ax: Axes, shape: tuple[int, int]) -> None:
    """Frame an (H, W) grid: one unit per cell, row 0 at the top, equal aspect, no ticks."""
    ax.set_xlim(-0.5, shape[1] - 0.5)
    ax.set_ylim(shape[0] - 0.5, -0.5)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])


def plot_heatmaps(run_dir: str | Path, out_path: str | Path) -> Path | None:
    """Panels of log(1 + visits) over the Maze at 0/50/100% of training, from ``run_dir/visits.pt``.

    One shared colour scale; walls drawn in grey, start and goal marked. Returns None if visits.pt is missing.
    """
    run_dir = Path(run_dir)
    data = load_pt(run_dir / "visits.pt")
    if data is None:
        return None
    from hrlfd.envs.maze import wall_grid

    counts = to_numpy(data["counts"]).astype(np.float64)
    if counts.ndim == 2:
        counts = counts[None]
    if counts.ndim != 3:
        raise ValueError(f"visits counts should be (K, H, W), got shape {counts.shape}")
    fractions = list(data.get("fractions", [k / max(len(counts) - 1, 1) for k in range(len(counts))]))
    walls = wall_grid().numpy()
    logc = np.log1p(np.clip(counts, 0.0, None))
    vmax = max(float(logc.max()), 1e-9)
    k = counts.shape[0]
    fig = Figure(figsize=(3.4 * k + 1.0, 3.3), dpi=110, layout="constrained")
    axes = fig.subplots(1, k, squeeze=False)[0]
    im = None
    for j, ax in enumerate(axes):
        im = ax.imshow(logc[j], cmap="viridis", vmin=0.0, vmax=vmax, interpolation="nearest")
        if walls.shape == logc.shape[1:]:
            draw_walls(ax, walls)
        mark_start_goal(ax, *maze_start_goal())
        style_maze_axes(ax, logc.shape[1:])
        frac = float(fractions[j]) if j < len(fractions) else math.nan
        ax.set_title(f"{frac:.0%} of training" if math.isfinite(frac) else f"panel {j}")
    fig.colorbar(im, ax=list(axes), shrink=0.85, label="log(1 + visits)")
    fig.suptitle(f"State visitation: {run_label(run_dir)} ({run_dir.name})")
    return save_figure(fig, out_path)


def _jittered_segments(paths: np.ndarray, mask: np.ndarray) -> list[np.ndarray]:
    """Each episode's kept (row, col) cells as (x, y), shifted by its own offset in [−0.2, 0.2]² plus
    N(0, 0.03²) per step so that overlapping episodes stay visible; seeded, so reproducible."""
    rng = np.random.default_rng(0)
    segments = []
    for i in range(paths.shape[0]):
        rc = paths[i][mask[i]]
        rc = rc[np.isfinite(rc).all(-1)]
        if len(rc) == 0:
            continue
        jitter = rng.uniform(-0.2, 0.2, size=2) + rng.normal(0.0, 0.03, size=rc.shape)
        xy = (rc + jitter)[:, ::-1]
        segments.append(xy if len(xy) > 1 else np.repeat(xy, 2, axis=0))
    return segments


def plot_maze_paths(run_dir: Path, data: dict[str, Any], out_path: str | Path) -> Path:
    """:func:`hrlfd.plots.plot_paths` on the Maze grid: ``data`` (eval_paths.pt) drawn thin, translucent and
    jittered over the walls, the demonstration (``run_dir/demo.pt``, if present) thick."""
    from hrlfd.envs.maze import wall_grid

    paths, mask = read_paths(data, grid=True)
    walls = wall_grid().numpy()
    fig = Figure(figsize=(7.0, 4.6), dpi=110, layout="constrained")
    ax = fig.add_subplot()
    ax.imshow(np.where(walls, 0.25, 1.0), cmap="gray", vmin=0.0, vmax=1.0, interpolation="nearest")
    segments = _jittered_segments(paths, mask)
    n = len(segments)
    alpha = float(np.clip(8.0 / max(n, 1), 0.08, 0.6))
    if segments:
        ax.add_collection(LineCollection(segments, colors="tab:blue", linewidths=0.8, alpha=alpha))
        ax.plot([], [], color="tab:blue", lw=0.8, label=f"agent ({n} episodes)")
    demo = load_pt(run_dir / "demo.pt")
    if demo is not None and "states" in demo:
        states = to_numpy(demo["states"]).astype(np.float64).reshape(-1, 2)
        ax.plot(states[:, 1], states[:, 0], color="tab:red", lw=3.5, alpha=0.85, label="demonstration")
    mark_start_goal(ax, *maze_start_goal())
    style_maze_axes(ax, walls.shape)
    ax.legend(fontsize="small", loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.set_title(f"Evaluation paths: {run_label(run_dir)} ({run_dir.name})")
    return save_figure(fig, out_path)
