"""Two viewers of a demonstration: a few summary lines, and a PNG of a Maze demo."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import torch

from hrlfd.data.demo_maze import demo_return, maze_cells, maze_reached_goal, recompute_step_rewards
from hrlfd.data.demonstration import DemoError, Demonstration
from hrlfd.envs.maze import MAZE_ENV_ID, MAZE_GOAL, MAZE_SHAPE, MAZE_START, wall_grid


def summarize_demo(demo: Demonstration) -> str:
    """A few human-readable lines: env, length, subgoal kind, actions, (recomputed) return, goal reach, whether the
    demo holds per-step env rewards (and their sum), metadata."""
    if demo.actions is None:
        acts = "no actions"
    elif demo.actions.dtype == torch.int64:
        acts = "discrete actions"
    else:
        acts = f"continuous actions (dim {demo.actions.shape[1]})"
    lines = [
        f"env: {demo.env_id}",
        f"length: {len(demo)} steps; {demo.subgoal_kind} subgoals (dim {demo.subgoals.shape[1]}); {acts}",
    ]
    ret = demo_return(demo)
    if ret is not None:
        reached = maze_reached_goal(demo)
        start, end = tuple(maze_cells(demo)[0].tolist()), tuple(maze_cells(demo)[-1].tolist())
        recorded = demo.metadata.get("return")
        how = "recomputed from the states" + (f"; recorded {recorded}" if recorded is not None else "")
        lines.append(f"return: {ret:.2f} ({how}); reaches goal: {'yes' if reached else 'no'}")
        lines.append(f"path: {start} -> {end}")
        if not reached:
            lines.append(
                f"incomplete: the goal {MAZE_GOAL} is appended to its states for the reachability term "
                "(demo_append_goal=true, the default; false keeps the states as they are)"
            )
    elif "return" in demo.metadata:
        lines.append(f"return: {demo.metadata['return']} (recorded)")
    lines.append(_rewards_line(demo))
    if demo.metadata:
        meta = ", ".join(f"{k}={v}" for k, v in demo.metadata.items())
        lines.append(f"metadata: {meta}")
    return "\n".join(lines)


def _rewards_line(demo: Demonstration) -> str:
    """Whether the demo holds its per-step env rewards r_t, their sum; else whether they can be recomputed."""
    if demo.rewards is not None:
        return f"rewards: recorded per step (sum {float(demo.rewards.double().sum()):.4f})"
    recomputed = recompute_step_rewards(demo)
    if recomputed is not None:
        return (
            f"rewards: not recorded; recomputed from the states (sum {float(recomputed.double().sum()):.4f})"
        )
    return "rewards: not recorded (methods that need them, such as ForgER, refuse this demo)"


def draw_maze_demo(demo: Demonstration, path: str | os.PathLike) -> Path:
    """Write a PNG of a Maze demo: walls, start S, goal G, the states as a path coloured by time, subgoals as x."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    if demo.env_id != MAZE_ENV_ID:
        raise DemoError(f"draw_maze_demo needs a '{MAZE_ENV_ID}' demo, got '{demo.env_id}'")
    path = Path(path)
    fig = Figure(figsize=(6.4, 5.2), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ax.imshow(wall_grid().numpy(), cmap="Greys", vmin=0, vmax=1.3, origin="upper")
    s = demo.states.numpy()
    t = np.arange(len(s))
    ax.plot(s[:, 1], s[:, 0], "-", color="0.6", lw=1, zorder=1)
    dots = ax.scatter(s[:, 1], s[:, 0], c=t, cmap="viridis", s=14, zorder=2)
    g = demo.absolute_subgoals().numpy()
    ax.scatter(g[:, 1], g[:, 0], marker="x", c="tab:red", s=30, zorder=3, label="subgoals")
    ax.scatter([MAZE_START[1]], [MAZE_START[0]], marker="s", c="tab:blue", s=80, zorder=4, label="start")
    ax.scatter(
        [MAZE_GOAL[1]], [MAZE_GOAL[0]], marker="*", c="gold", edgecolors="k", s=200, zorder=4, label="goal"
    )
    fig.colorbar(dots, ax=ax, label="step")
    ret = demo.metadata.get("return")
    if type(ret) not in (int, float):
        ret = demo_return(demo)
    ax.set_title(f"{demo.env_id}: {len(demo)} steps, return {ret:.2f}")
    ax.legend(loc="lower right", fontsize=7)
    ax.set_xticks(range(MAZE_SHAPE[1]))
    ax.set_yticks(range(MAZE_SHAPE[0]))
    ax.tick_params(labelsize=6)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    return path
