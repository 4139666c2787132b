"""Where a Maze manager sends the agent: its noise-free subgoal π_h(s) from every free cell of a checkpoint.

For each free cell s the manager's absolute subgoal g = π_h(s) is rounded to a cell and classed by the BFS distance
to the goal d: ``+`` progress (d(g) < d(s)), ``0`` none, ``-`` backwards, ``W`` a wall cell (unreachable). Prints the
map and the shares, and draws arrows s → g over the maze (green progress, red backwards, black into a wall).
Read beside a stalled learning curve, a map of ``-``/``W`` shows a manager sending the agent backwards or into
walls. A diagnostic: it reads one run's checkpoint once and asserts nothing.

    python benchmarks/diagnostics/maze_subgoal_map.py RUN_DIR [--out map.png]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch
from tensordict import TensorDict


def subgoal_map(run_dir: Path) -> dict:
    from hrlfd.envs.maze import MAZE_SHAPE, bfs_distances, free_cells, wall_grid
    from hrlfd.evaluate import load_run_agent
    from hrlfd.registry import recipe_module

    cfg, agent = load_run_agent(recipe_module("maze"), run_dir)
    cells = free_cells().float()
    with torch.no_grad():
        g = agent.manager(TensorDict({"observation": cells}, [len(cells)]))["action"]
        psi_dist = (agent.psi(cells) - agent.psi(g)).norm(dim=-1)
    target = g.round().long()
    target[:, 0].clamp_(0, MAZE_SHAPE[0] - 1)
    target[:, 1].clamp_(0, MAZE_SHAPE[1] - 1)
    walls, d = wall_grid(), bfs_distances()
    rc = cells.long()
    in_wall = walls[target[:, 0], target[:, 1]]
    gain = (d[rc[:, 0], rc[:, 1]] - d[target[:, 0], target[:, 1]]).float()
    kind = np.where(in_wall, "W", np.where(gain > 0, "+", np.where(gain == 0, "0", "-")))
    return {
        "cells": cells.numpy(),
        "subgoals": g.numpy(),
        "kind": kind,
        "gain": gain.numpy(),
        "psi_dist": psi_dist.numpy(),
        "epsilon": cfg.epsilon,
        "walls": walls.numpy(),
    }


def draw(result: dict, out: Path, title: str) -> None:
    from matplotlib.figure import Figure

    from hrlfd.plots import mark_start_goal, maze_start_goal, save_figure, style_maze_axes

    fig = Figure(figsize=(7.0, 4.8), dpi=110, layout="constrained")
    ax = fig.add_subplot()
    ax.imshow(np.where(result["walls"], 0.25, 1.0), cmap="gray", vmin=0.0, vmax=1.0, interpolation="nearest")
    colours = {"+": "tab:green", "0": "tab:gray", "-": "tab:red", "W": "black"}
    for (r, c), (gr, gc), k in zip(result["cells"], result["subgoals"], result["kind"]):
        ax.annotate(
            "", xy=(gc, gr), xytext=(c, r), arrowprops={"arrowstyle": "->", "color": colours[k], "lw": 0.8}
        )
    mark_start_goal(ax, *maze_start_goal())
    style_maze_axes(ax, result["walls"].shape)
    ax.set_title(title, fontsize="small")
    save_figure(fig, out)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run_dir", type=Path)
    p.add_argument("--out", type=Path, default=None)
    args = p.parse_args()
    res = subgoal_map(args.run_dir)
    grid = [["#" if w else " " for w in row] for row in res["walls"]]
    for (r, c), k in zip(res["cells"].astype(int), res["kind"]):
        grid[r][c] = k
    print("\n".join("".join(row) for row in grid))
    n = len(res["kind"])
    shares = {k: int((res["kind"] == k).sum()) for k in "+0-W"}
    print(f"cells: {n}; " + ", ".join(f"{k}: {v}" for k, v in shares.items()))
    reachable = res["kind"] != "W"
    print(f"mean BFS progress of a reachable subgoal: {res['gain'][reachable].mean():.2f} cells")
    print(f"share of subgoals beyond the adjacency radius ε: {(res['psi_dist'] > res['epsilon']).mean():.2f}")
    if args.out is not None:
        draw(res, args.out, f"{args.run_dir.name}: manager subgoals ({shares['+']}/{n} make progress)")
        print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
