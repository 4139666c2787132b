"""Maze demo facts (goal reached, reach points, recomputed return and per-step rewards) and the authors' importer.

The authors' Maze demos are the HRLfD-RbRS paper's (Gao et al., Neural Processing Letters 56:184, 2024) three-file
NumPy demos ``Maze_{state,action,subgoal}_demo_*.npy``.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import torch

from hrlfd.data.demo_validation import validate_demo
from hrlfd.data.demonstration import DemoError, Demonstration
from hrlfd.envs.maze import MAZE_ENV_ID, MAZE_GOAL, bfs_distances

#: The Maze's truncation horizon: a shorter Maze episode ended by entering the goal.
MAZE_MAX_STEPS = 200


def maze_cells(demo: Demonstration) -> torch.Tensor:
    """The demo's states as integer (row, col) cells, (T, 2) int64."""
    return demo.states.round().long()


def maze_reached_goal(demo: Demonstration) -> bool:
    """Whether a Maze demo ends by entering the goal: ``metadata["reached_goal"]`` if recorded, else inferred
    (the episode stopped before the 200-step limit with its last state next to G)."""
    recorded = demo.metadata.get("reached_goal")
    if isinstance(recorded, bool):
        return recorded
    last = maze_cells(demo)[-1]
    return len(demo) < MAZE_MAX_STEPS and int(bfs_distances()[last[0], last[1]]) == 1


def maze_reach_points(demo: Demonstration, append_goal: bool = True) -> torch.Tensor:
    """The demo's goal-space states φ(s^D_j) for the reachability term, in time order. A demo that does not reach
    the goal gets G appended as its last point when ``append_goal`` (Gao et al. 2024, §5.1: "if there are only
    incomplete demonstrations, we could add the state of goal at the end")."""
    points = demo.states[:, :2].float()
    if append_goal and not maze_reached_goal(demo):
        points = torch.cat([points, torch.tensor([MAZE_GOAL], dtype=torch.float32)])
    return points


def demo_return(demo: Demonstration) -> float | None:
    """The env return recomputed from the states, where the env allows it (else None).

    Maze: ``0.1 · (d(s_0) − d(s_end))`` with d the BFS distance to G and s_end = G if the demo reaches the goal,
    else its last state (the state after the last action is not stored, so a time-out is exact to ±0.1).
    """
    if demo.env_id != MAZE_ENV_ID:
        return None
    dist = bfs_distances()
    cells = maze_cells(demo)
    d0 = int(dist[cells[0, 0], cells[0, 1]])
    d_end = 0 if maze_reached_goal(demo) else int(dist[cells[-1, 0], cells[-1, 1]])
    return round(0.1 * (d0 - d_end), 6)


def maze_step_rewards(states: torch.Tensor, next_states: torch.Tensor) -> torch.Tensor:
    """The Maze's reward for the transitions ``states → next_states`` (cells (row, col) of any leading shape (..., 2)),
    float32 of shape (...): r = 0.1 · sign(d(s) − d(s')) with d the BFS distance to G (:class:`MazeEnv`'s own
    definition: a step toward G earns 0.1, one away −0.1, a bump into a wall 0, entering G 0.1)."""
    dist = bfs_distances()
    s, s_next = states.round().long(), next_states.round().long()
    d_old, d_new = dist[s[..., 0], s[..., 1]], dist[s_next[..., 0], s_next[..., 1]]
    return 0.1 * torch.sign(d_old - d_new).to(torch.float32)


def recompute_step_rewards(demo: Demonstration) -> torch.Tensor | None:
    """(T,) float32 per-step env rewards r_t of a demo recomputed from its states, where the env allows (else None).

    Maze: r_t = :func:`maze_step_rewards` (s_t, s_{t+1}). The state after the last action is not stored: it is G if
    the demo reaches the goal (r_{T−1} = 0.1, exact), else taken as the last state (r_{T−1} = 0, exact to ±0.1 on
    that one step, the convention of :func:`demo_return`, whose value the rewards sum to).
    """
    if demo.env_id != MAZE_ENV_ID:
        return None
    cells = maze_cells(demo)
    last = torch.tensor([MAZE_GOAL]) if maze_reached_goal(demo) else cells[-1:]
    return maze_step_rewards(cells, torch.cat([cells[1:], last]))


def _load_npy(path: str | os.PathLike, what: str) -> np.ndarray:
    p = Path(path)
    if not p.is_file():
        raise DemoError(f"authors' {what} file '{p}' not found")
    try:
        return np.load(p, allow_pickle=False)
    except Exception as e:
        raise DemoError(
            f"authors' {what} file '{p}' is not a readable .npy array ({type(e).__name__})"
        ) from None


def import_authors_maze(
    states_path: str | os.PathLike, actions_path: str | os.PathLike, subgoals_path: str | os.PathLike
) -> Demonstration:
    """Import one of the authors' three-file NumPy Maze demos (``Maze_{state,action,subgoal}_demo_*.npy``).

    Expected: states (T, 2) integer (row, col) before each action; actions (T,) integer 0=up, 1=down, 2=left,
    3=right; subgoals (T, 1, 2) (or (T, 2)) float absolute (row, col). Metadata: source="authors", steps, the
    recomputed return and reached_goal. The files hold no rewards: ``rewards`` stays None (the Maze's are
    recomputed from the states by :meth:`~hrlfd.data.demonstration.Demonstration.env_rewards`).
    """
    states = _load_npy(states_path, "states")
    actions = _load_npy(actions_path, "actions")
    subgoals = _load_npy(subgoals_path, "subgoals")
    if states.ndim != 2 or states.shape[1] != 2:
        raise DemoError(f"authors' states file '{states_path}' must have shape (T, 2), got {states.shape}")
    if not np.issubdtype(states.dtype, np.integer):
        raise DemoError(
            f"authors' states file '{states_path}' must hold integers (int64), got {states.dtype}"
        )
    if actions.ndim != 1:
        raise DemoError(f"authors' actions file '{actions_path}' must have shape (T,), got {actions.shape}")
    if not np.issubdtype(actions.dtype, np.integer):
        raise DemoError(
            f"authors' actions file '{actions_path}' must hold integers (int64), got {actions.dtype}"
        )
    if subgoals.ndim == 3 and subgoals.shape[1:] == (1, 2):
        subgoals = subgoals[:, 0]
    if subgoals.ndim != 2 or subgoals.shape[1] != 2:
        raise DemoError(
            f"authors' subgoals file '{subgoals_path}' must have shape (T, 1, 2) or (T, 2), got {subgoals.shape}"
        )
    if not np.issubdtype(subgoals.dtype, np.floating):
        raise DemoError(
            f"authors' subgoals file '{subgoals_path}' must hold floats (float32), got {subgoals.dtype}"
        )
    demo = Demonstration(
        states=torch.as_tensor(states.astype(np.float32)),
        subgoals=torch.as_tensor(subgoals.astype(np.float32)),
        actions=torch.as_tensor(actions.astype(np.int64)),
        env_id=MAZE_ENV_ID,
        subgoal_kind="absolute",
        metadata={"source": "authors", "files": [str(states_path), str(actions_path), str(subgoals_path)]},
    )
    validate_demo(demo, str(states_path))
    reached = maze_reached_goal(demo)
    demo.metadata.update(steps=len(demo), reached_goal=reached)
    demo.metadata["return"] = demo_return(demo)
    return demo
