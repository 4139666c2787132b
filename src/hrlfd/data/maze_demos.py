"""Maze demonstrations of three qualities, made by a BFS planner run in the real (noisy) :class:`MazeEnv`.

They stand in for the three Maze demos of the HRLfD-RbRS paper (Gao et al., Neural Processing Letters 56:184,
2024; ``Maze_*_demo_{3,4,5}.npy``): quality 3 and 4 time out at 200 steps 28 and 12 BFS steps short of the goal
(returns ≈ 3.0 and ≈ 4.6), quality 5 reaches the goal (return 5.8). The planner heads for a *target* cell on the
optimal S→G path at BFS distance ``d_end`` from G and, once there, keeps trying to stay (it bumps into an adjacent
wall) or to return after a random action pushed it off.

Recorded like the authors' demos: the state before each action, the planner's action *before* the env's 25 %
random replacement, and the absolute subgoal in use, re-chosen every ``k`` steps as the cell ``k`` steps ahead on
the planner's route (or the target if closer); and the env reward r_t of each step (the reward the env returned for
that action at s_t), which sums to the recorded return.

``python -m hrlfd.data.maze_demos`` regenerates the shipped files ``demos/maze_q{3,4,5}.pt``.
"""

from __future__ import annotations

from pathlib import Path

import torch

from hrlfd.data.demo import SHIPPED_DEMO_DIR, Demonstration, save_demo
from hrlfd.envs.maze import (
    ACTION_MOVES,
    MAZE_ENV_ID,
    MAZE_GOAL,
    MAZE_START,
    MazeEnv,
    bfs_distances,
    wall_grid,
)

#: BFS distance to G of the planner's target cell, per quality.
TARGET_DISTANCE: dict[int, int] = {3: 28, 4: 12, 5: 0}
#: Accepted band of the episode return, per quality (inclusive).
RETURN_BAND: dict[int, tuple[float, float]] = {3: (2.8, 3.2), 4: (4.4, 4.8), 5: (5.8, 5.8)}
_TOL = 1e-6

Cell = tuple[int, int]


class _BfsPlanner:
    """Greedy BFS-optimal moves toward one target cell (ties broken in action order up, down, left, right)."""

    def __init__(self, target: Cell) -> None:
        self.target = target
        self.walls: list[list[bool]] = wall_grid().tolist()
        self.dist: list[list[int]] = bfs_distances(target).tolist()
        # Staying at the target = bumping into an adjacent wall; with none, step off (and come back).
        self.stay_action = next(
            (a for a, (dr, dc) in enumerate(ACTION_MOVES) if self.walls[target[0] + dr][target[1] + dc]), 0
        )

    def action(self, cell: Cell) -> int:
        """The first action whose move lowers the BFS distance to the target (the stay action at the target)."""
        d = self.dist[cell[0]][cell[1]]
        if d == 0:
            return self.stay_action
        for a, (dr, dc) in enumerate(ACTION_MOVES):
            r, c = cell[0] + dr, cell[1] + dc
            if not self.walls[r][c] and self.dist[r][c] == d - 1:
                return a
        raise RuntimeError(f"no BFS move from {cell} toward {self.target}")  # unreachable in the Maze

    def route(self, cell: Cell) -> list[Cell]:
        """The cells the planner would visit from ``cell`` to the target, both included."""
        path = [cell]
        while path[-1] != self.target:
            dr, dc = ACTION_MOVES[self.action(path[-1])]
            path.append((path[-1][0] + dr, path[-1][1] + dc))
        return path


def target_cell(d_end: int) -> Cell:
    """The cell at BFS distance ``d_end`` from G on the (tie-broken) optimal path from S to G."""
    path = _BfsPlanner(MAZE_GOAL).route(MAZE_START)
    if not 0 <= d_end < len(path):
        raise ValueError(f"d_end must lie in [0, {len(path) - 1}], got {d_end}")
    return path[len(path) - 1 - d_end]


def _rollout(
    planner: _BfsPlanner, seed: int, k: int
) -> tuple[list[Cell], list[int], list[Cell], list[float], float, bool]:
    """One episode in ``MazeEnv(seed=seed)``: states, planner actions, subgoals, env rewards, return, reached_goal."""
    env = MazeEnv(seed=seed)
    td = env.reset()
    states: list[Cell] = []
    actions: list[int] = []
    subgoals: list[Cell] = []
    rewards: list[float] = []
    total = 0.0
    subgoal = planner.target
    terminated = False
    for t in range(env.max_steps):
        r, c = (int(v) for v in td["observation"].tolist())
        cell = (r, c)
        if t % k == 0:
            route = planner.route(cell)
            subgoal = route[min(k, len(route) - 1)]
        a = planner.action(cell)
        states.append(cell)
        actions.append(a)
        subgoals.append(subgoal)
        td["action"] = torch.tensor(a, dtype=torch.int64)
        nxt = env.step(td)["next"]
        rewards.append(float(nxt["reward"]))
        total += rewards[-1]
        terminated = bool(nxt["terminated"])
        if bool(nxt["done"]):
            break
        td = nxt
    return states, actions, subgoals, rewards, round(total, 6), terminated


def make_maze_demo(quality: int, seed: int = 0, k: int = 10, max_seeds: int = 100) -> Demonstration:
    """A Maze demo of the given quality (3, 4 or 5) from the BFS planner, deterministic for a given ``seed``.

    Episodes are run with env seeds ``seed, seed + 1, ...`` (at most ``max_seeds``) until the return falls in
    :data:`RETURN_BAND`; ``metadata["seed"]`` is the seed used. ``k`` is the subgoal re-choice interval.
    """
    if quality not in TARGET_DISTANCE:
        raise ValueError(f"quality must be one of {sorted(TARGET_DISTANCE)}, got {quality!r}")
    if not isinstance(k, int) or k < 1:
        raise ValueError(f"k must be a positive int, got {k!r}")
    target = target_cell(TARGET_DISTANCE[quality])
    planner = _BfsPlanner(target)
    lo, hi = RETURN_BAND[quality]
    for s in range(seed, seed + max_seeds):
        states, actions, subgoals, rewards, ret, reached = _rollout(planner, s, k)
        if lo - _TOL <= ret <= hi + _TOL and (reached or quality != 5):
            return Demonstration(
                states=torch.tensor(states, dtype=torch.float32),
                subgoals=torch.tensor(subgoals, dtype=torch.float32),
                actions=torch.tensor(actions, dtype=torch.int64),
                rewards=torch.tensor(rewards, dtype=torch.float32),
                env_id=MAZE_ENV_ID,
                subgoal_kind="absolute",
                metadata={
                    "quality": quality,
                    "return": ret,
                    "steps": len(states),
                    "reached_goal": reached,
                    "source": "planner",
                    "seed": s,
                    "k": k,
                    "target": list(target),
                },
            )
    raise RuntimeError(
        f"no seed in [{seed}, {seed + max_seeds}) gives a quality-{quality} return in [{lo}, {hi}]"
    )


def write_shipped_maze_demos(folder: str | Path = SHIPPED_DEMO_DIR) -> dict[str, Path]:
    """Generate ``maze_q3.pt``, ``maze_q4.pt`` and ``maze_q5.pt`` (seed 0, k = 10) into ``folder``."""
    return {
        f"maze_q{q}": save_demo(make_maze_demo(q), Path(folder) / f"maze_q{q}.pt") for q in TARGET_DISTANCE
    }


if __name__ == "__main__":
    from hrlfd.data.demo import load_demo, summarize_demo

    for name, p in write_shipped_maze_demos().items():
        print(f"== {name} -> {p}\n{summarize_demo(load_demo(p))}")
