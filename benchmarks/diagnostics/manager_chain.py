"""Where a Maze run's deterministic manager leads: the chain of its subgoals from the start, from a checkpoint.

An evaluation episode follows the noise-free manager π_h (HRAC's protocol), so a state x with π_h(x) ≈ x is a
trap: the controller reaches the subgoal, the manager proposes it again, and the episode times out. This script
reads a run's latest checkpoint and, with no training and no env, follows the chain

    x_{j+1} = argmin_{c free, d(x_j, c) ≤ k} d(c, π_h(x_j)),   x_0 = the start,

(exact BFS step distances d, a subgoal in a wall standing for its nearest free cells; an idealized controller
that ends its k steps at the free cell nearest the subgoal) until it reaches the goal or 20 subgoals. It reports
how many free cells x have d(x, π_h(x)) ≤ 1 (the manager proposes to stay), where the chain stalls, and, to check
the idealization against the real agent, an evaluation of the checkpoint (the recipe's 50 episodes and seed) with
the cell its episodes visit most in their second half; with ``--training-gate`` also an evaluation under the
training-time gate (the manager's noise and HRAC's adjacency filter); with ``--critic`` also, where the chain
stalls at x, the manager's critic Q₁(x, g) at π_h(x) and at the cells 0, 2, 4, … 10 steps further along a
shortest route to G (does the critic tell progress from staying?). Asserts nothing. Figures:
``docs/results/maze_screen/manager_chain.md``.

    python benchmarks/diagnostics/manager_chain.py RUN_DIR [RUN_DIR ...] [--training-gate] [--critic]
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import torch
from tensordict import TensorDict

from hrlfd.envs.maze import MAZE_GOAL, MAZE_SHAPE, MAZE_START, bfs_distances, cell_distance_table, wall_grid
from hrlfd.evaluate import evaluate, load_run_agent
from hrlfd.registry import recipe_module

MAX_HOPS = 20


def last_eval(run_dir: Path) -> str:
    """The last logged ``eval_reward`` of a run (its curve's end), as text."""
    with open(run_dir / "metrics.csv") as f:
        rewards = [r["eval_reward"] for r in csv.DictReader(f) if r.get("eval_reward")]
    return f"{float(rewards[-1]):.2f}" if rewards else "–"


def manager_chain(manager, k: int) -> tuple[int, float, list[tuple[int, int]]]:
    """(cells where π_h stays, the mean d(x, π_h(x)) over free x, the chain of cells from the start) under an
    idealized controller."""
    cols = MAZE_SHAPE[1]
    dist = cell_distance_table()
    free = (~wall_grid()).nonzero()
    with torch.no_grad():
        goal = manager(TensorDict({"observation": free.float()}, [len(free)]))["action"]
    g = goal.round().long()
    g[:, 0].clamp_(0, MAZE_SHAPE[0] - 1)
    g[:, 1].clamp_(0, MAZE_SHAPE[1] - 1)
    here, there = free[:, 0] * cols + free[:, 1], g[:, 0] * cols + g[:, 1]
    stays = int((dist[here, there] <= 1).sum())
    mean_reach = float(dist[here, there].mean())
    within = dist[here][:, here] <= k  # [x, c]: c reachable from x in k steps
    cost = torch.where(within, dist[here][:, there].T, torch.inf)  # [x, c]: d(c, π_h(x))
    step = cost.argmin(1)
    index = {tuple(c): i for i, c in enumerate(free.tolist())}
    cell, end = index[MAZE_START], index[MAZE_GOAL]
    chain = [MAZE_START]
    while cell != end and len(chain) <= MAX_HOPS:
        cell = int(step[cell])
        chain.append(tuple(free[cell].tolist()))
    return stays, mean_reach, chain


def critic_along_route(recipe, cfg, agent, run: Path, cell: tuple[int, int]) -> str:
    """Q₁(x, g) of the run's manager critic at x = ``cell``, for g = π_h(x) and the cells 0, 2, … 10 steps
    further along the demo planner's shortest route to G."""
    from hrlfd.checkpoint import STATE_FILE, checkpoint_path, load_state
    from hrlfd.data.maze_demos import _BfsPlanner

    state = load_state(checkpoint_path(run) / STATE_FILE)
    demo = recipe.load_task_demo(cfg.demo) if cfg.demo else None
    losses = recipe.make_losses(cfg, agent, demo, torch.device("cpu"))
    losses.manager.load_state_dict(state["modules"]["manager_loss"])
    critic = losses.manager.critics[0]
    x = torch.tensor([cell], dtype=torch.float32)
    route = _BfsPlanner(MAZE_GOAL).route(cell)
    with torch.no_grad():
        proposal = agent.manager(TensorDict({"observation": x}, [1]))["action"]
        parts = [f"π_h(x) = ({proposal[0, 0]:.2f}, {proposal[0, 1]:.2f}): {critic(x, proposal).item():.3f}"]
        for ahead in range(0, 11, 2):
            g = torch.tensor([route[min(ahead, len(route) - 1)]], dtype=torch.float32)
            parts.append(
                f"{ahead} ahead {tuple(route[min(ahead, len(route) - 1)])}: {critic(x, g).item():.3f}"
            )
    return "Q₁ " + "; ".join(parts)


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs", nargs="+", type=Path)
    p.add_argument("--training-gate", action="store_true", help="also evaluate with the training-time gate")
    p.add_argument("--critic", action="store_true", help="Q₁ at the stall cell along the route to G")
    a = p.parse_args(argv)
    torch.set_num_threads(1)
    recipe = recipe_module("maze")
    to_goal = bfs_distances()
    critic_lines: list[str] = []
    gate = " training gate: reward, success |" if a.training_gate else ""
    print(
        "| run | last logged eval | manager stays (of 126 cells) | mean d(x, π_h(x)) | chain from the start | checkpoint's eval:"
        f" reward, success | most visited cell, second half |{gate}"
    )
    print("|---|---|---|---|---|---|---|" + ("---|" if a.training_gate else ""))
    for run in a.runs:
        cfg, agent = load_run_agent(recipe, run)
        stays, mean_reach, chain = manager_chain(agent.manager, cfg.k)
        end = chain[-1]
        where = (
            f"goal in {len(chain) - 1} subgoals"
            if end == MAZE_GOAL
            else f"stalls at {end} ({int(to_goal[end])} steps from G)"
        )
        env, seed = recipe.make_eval_env(cfg, 50, None)
        torch.manual_seed(seed)
        res = evaluate(env, agent.eval_policy, recipe.eval_steps(cfg))
        half = res.paths.shape[1] // 2
        cells = res.paths[:, half:][res.mask[:, half:]].round().long()
        if len(cells):
            ids, counts = (cells[:, 0] * MAZE_SHAPE[1] + cells[:, 1]).unique(return_counts=True)
            top = int(ids[counts.argmax()])
            visited = f"{(top // MAZE_SHAPE[1], top % MAZE_SHAPE[1])} ({int(counts.max())} steps)"
        else:
            visited = "– (all episodes ended)"
        row = f"| {run.name} | {last_eval(run)} | {stays} | {mean_reach:.1f} | {where} | {res.reward:.2f}, {res.success:.2f} | {visited} |"
        if a.training_gate:
            env, _ = recipe.make_eval_env(cfg, 50, None)
            torch.manual_seed(seed)
            noisy = evaluate(env, agent.policy, recipe.eval_steps(cfg))
            row += f" {noisy.reward:.2f}, {noisy.success:.2f} |"
        print(row)
        if a.critic and end != MAZE_GOAL:
            critic_lines.append(
                f"{run.name}, stalled at {end}: " + critic_along_route(recipe, cfg, agent, run, end)
            )
    for line in critic_lines:
        print(line)


if __name__ == "__main__":
    main()
