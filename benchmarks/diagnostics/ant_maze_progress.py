"""How far along the U does an Ant Maze checkpoint get? Distances to the evaluation goal, per episode.

HRAC's success rate at G = (0, 16) reads 0 until the ant ends within 5 of G, so it says nothing about a run that
already rounds both corners. This rolls out a run's latest checkpoint as its evaluation does (deterministic, the
run's evaluation seed, 500 steps) and prints, per episode, the closest distance to G and the step it is reached
at, the final distance, the route progress max_t ℓ(φ(s_t)) (arc length along the planner's cell route,
:func:`hrlfd.data.ant_maze_planner.cell_route`, of the nearest route point; the route is 48 long) and the success
rate. A diagnostic: it reads one run's checkpoint once and asserts nothing.

    python benchmarks/diagnostics/ant_maze_progress.py runs/ant_maze-rbrs-q4-s0 --episodes 20
"""

from __future__ import annotations

import argparse
from pathlib import Path

import torch

from hrlfd.data.ant_maze_planner import cell_route
from hrlfd.envs.ant_maze import ANT_MAZE_EVAL_GOAL, ANT_MAZE_SUCCESS_DISTANCE
from hrlfd.evaluate import evaluate, load_run_agent
from hrlfd.registry import recipe_module


def route_progress(xy: torch.Tensor, route: torch.Tensor, resolution: float = 0.1) -> torch.Tensor:
    """Arc length along the polyline ``route`` of the route point nearest to each ``xy`` (any leading shape)."""
    seg = route[1:] - route[:-1]
    lengths = seg.norm(dim=-1)
    steps = [torch.arange(0.0, float(n), resolution) for n in lengths]
    points = torch.cat([route[i] + seg[i] * (s / lengths[i]).unsqueeze(-1) for i, s in enumerate(steps)])
    arc = torch.cat([s + lengths[:i].sum() for i, s in enumerate(steps)])
    nearest = torch.cdist(xy.reshape(-1, 2), points).argmin(-1)
    return arc[nearest].reshape(xy.shape[:-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", type=Path)
    parser.add_argument("--episodes", type=int, default=20)
    args = parser.parse_args()
    torch.set_num_threads(1)
    recipe = recipe_module("ant_maze")
    cfg, agent = load_run_agent(recipe, args.run_dir)
    env, seed = recipe.make_eval_env(cfg, args.episodes, None)  # the run's own evaluation seed
    torch.manual_seed(seed)
    res = evaluate(
        env, agent.eval_policy, recipe.eval_steps(cfg), goal_dim=recipe.rollout_info(cfg)["goal_dim"]
    )
    goal = torch.tensor(ANT_MAZE_EVAL_GOAL, dtype=torch.float32)
    dist = (res.paths - goal).norm(dim=-1).masked_fill(~res.mask, float("inf"))
    last = res.mask.sum(-1) - 1
    final = dist.gather(-1, last.unsqueeze(-1)).squeeze(-1)
    route = torch.as_tensor(cell_route(), dtype=torch.float32)
    progress = route_progress(res.paths, route).masked_fill(~res.mask, 0).amax(-1)
    print(
        f"{args.run_dir}: {args.episodes} evaluation episodes (seed {seed}), success radius {ANT_MAZE_SUCCESS_DISTANCE}"
    )
    print(f"  success {res.success:.2f}   return {res.reward:.0f}")
    print("  closest to G: " + " ".join(f"{v:.1f}" for v in dist.amin(-1).tolist()))
    print("  at step:      " + " ".join(f"{int(v)}" for v in dist.argmin(-1).tolist()))
    print("  final to G:   " + " ".join(f"{v:.1f}" for v in final.tolist()))
    print(
        f"  route progress (of {float((route[1:] - route[:-1]).norm(dim=-1).sum()):.0f}): "
        + " ".join(f"{v:.0f}" for v in progress.tolist())
    )
    print(f"  median closest {dist.amin(-1).median():.1f}, median progress {progress.median():.0f}")


if __name__ == "__main__":
    main()
