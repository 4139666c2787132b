"""Where a Maze run's controller changed between two checkpoints: over every pair (s, g) of free cells with
1 ≤ d_BFS(s, g) ≤ k, the probability π(a | s, g) puts on the actions that bring the agent closer to g (a move into
a wall stays put), at each checkpoint; then the pairs where that probability dropped most, with both action
distributions. No env and no training: the controllers' networks on the grid of inputs.

    python benchmarks/diagnostics/controller_flips.py BEFORE_RUN_DIR AFTER_RUN_DIR [--top 12] [--drop 0.3]
"""

from __future__ import annotations

import argparse

import torch

from hrlfd.envs.maze import ACTION_MOVES, free_cell_distances, free_cells, wall_grid
from hrlfd.evaluate import load_run_agent
from hrlfd.registry import recipe_module

ACTIONS = ("up", "down", "left", "right")


def closer_actions(k: int) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """(cells [F, 2], s index [P], g index [P], closer [P, 4]): every free-cell pair 1 ≤ d ≤ k and, per action,
    1.0 where the cell it leads to is nearer g by BFS."""
    cells, dist, walls = free_cells(), free_cell_distances(), wall_grid()
    index = torch.full(walls.shape, -1, dtype=torch.long)
    index[cells[:, 0], cells[:, 1]] = torch.arange(len(cells))
    moves = torch.tensor(ACTION_MOVES)
    target = cells[:, None, :] + moves[None, :, :]  # [F, 4, 2]
    into_wall = walls[target[..., 0], target[..., 1]]
    after = torch.where(into_wall, torch.arange(len(cells))[:, None], index[target[..., 0], target[..., 1]])
    pairs = ((dist >= 1) & (dist <= k)).nonzero()
    s, g = pairs[:, 0], pairs[:, 1]
    closer = (dist[after[s], g[:, None]] < dist[s, g][:, None]).float()
    return cells, s, g, closer


@torch.no_grad()
def action_probs(agent, obs: torch.Tensor, sub: torch.Tensor) -> torch.Tensor:
    """π(· | s, g) of a checkpoint's controller, [P, 4]."""
    return torch.softmax(agent.ctrl_net(obs, sub), -1)


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("before")
    p.add_argument("after")
    p.add_argument("--top", type=int, default=12)
    p.add_argument("--drop", type=float, default=0.3)
    args = p.parse_args()
    torch.set_num_threads(1)
    recipe = recipe_module("maze")
    cfg, agent_before = load_run_agent(recipe, args.before)
    _, agent_after = load_run_agent(recipe, args.after)
    k = cfg.k
    cells, s, g, closer = closer_actions(k)
    obs, sub = cells[s].float(), cells[g].float()
    before = action_probs(agent_before, obs, sub)
    after = action_probs(agent_after, obs, sub)
    p_before, p_after = (before * closer).sum(-1), (after * closer).sum(-1)
    for name, probs, good in (("before", before, p_before), ("after", after, p_after)):
        entropy = -(probs * probs.clamp_min(1e-12).log()).sum(-1)
        print(
            f"{name}: mean P(closer action) {good.mean():.3f} over {len(s)} pairs (1 ≤ d ≤ {k}), "
            f"mean entropy {entropy.mean():.3f} nats"
        )
    change = p_after - p_before
    print(
        f"pairs whose P(closer action) dropped by > {args.drop}: {int((change < -args.drop).sum())}, "
        f"rose by > {args.drop}: {int((change > args.drop).sum())}"
    )
    dist = free_cell_distances()
    for i in torch.argsort(change)[: args.top].tolist():
        fmt = lambda q: " ".join(f"{a} {v:.2f}" for a, v in zip(ACTIONS, q.tolist()))  # noqa: E731
        print(
            f"  s {tuple(cells[s[i]].tolist())} g {tuple(cells[g[i]].tolist())} d {int(dist[s[i], g[i]])}: "
            f"P(closer) {p_before[i]:.2f} -> {p_after[i]:.2f}; before [{fmt(before[i])}] after [{fmt(after[i])}]"
        )


if __name__ == "__main__":
    main()
