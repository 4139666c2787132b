"""The reachability hinge across the gap an incomplete demo leaves: from the demo's last state to the goal G.

A Maze demo that times out gets G appended as its last point (``demo_append_goal``), so the demo's points jump
from its last state to G, d_BFS apart. Along the shortest path between the two, a subgoal can be up to about
half that gap from every demo point: with a radius m below it, the hinge H(d, m) = [d/m − 1]_+ penalizes the very
subgoals that lead to G. This script measures it with the recipe's own term (``make_reachability`` on the
configured reading, exact BFS distances by default): for every cell x on a shortest path from the demo's last
state to G, the agent at x and its subgoal the cell ``--ahead`` steps further along the path (or G), it reports
the largest H and the largest η₁·H, the term the manager's actor loss gets. No training; it asserts nothing.
Figures: ``docs/results/maze_screen/reach_gap.md``.

    python benchmarks/diagnostics/reach_gap.py --demos maze_q3 maze_q4 maze_q5 --m 3 5 8 10 14
"""

from __future__ import annotations

import argparse

import torch

from hrlfd.agents.discrete import make_reachability
from hrlfd.data.maze_demos import _BfsPlanner
from hrlfd.envs.maze import MAZE_GOAL
from hrlfd.recipes.hrl_discrete import load_task_demo
from hrlfd.registry import build_config


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--demos", nargs="+", default=["maze_q3", "maze_q4", "maze_q5"])
    p.add_argument("--m", nargs="+", type=float, default=[3, 5, 8, 10, 14])
    p.add_argument("--ahead", type=int, default=10, help="the subgoal's steps ahead of the agent on the path")
    p.add_argument(
        "overrides", nargs="*", help="key=value of the maze recipe (the reading; default: its own)"
    )
    a = p.parse_args(argv)
    base = build_config("maze", a.overrides)
    print(
        f"reading: reach_demo={base.reach_demo} reach_form={base.reach_form} reach_distance={base.reach_distance}"
        f" window={base.reach_window} η₁={base.eta_reachability:g}; subgoal {a.ahead} steps ahead on the path"
    )
    print("\n| demo | last state | steps to G | m | max H | max η₁·H | path cells with H > 0 |")
    print("|---|---|---|---|---|---|---|")
    for name in a.demos:
        demo = load_task_demo(name)
        end = tuple(demo.states[-1, :2].long().tolist())
        path = _BfsPlanner(MAZE_GOAL).route(end)  # the demo planner's shortest route to G
        here = torch.tensor(path, dtype=torch.float32)
        target = torch.tensor([path[min(i + a.ahead, len(path) - 1)] for i in range(len(path))]).float()
        for m in a.m:
            cfg = build_config("maze", [*a.overrides, f"demo={name}", f"m={m:g}"])
            term = make_reachability(cfg, demo)
            hinge = term(here, target)
            print(
                f"| {name} | {end} | {len(path) - 1} | {m:g} | {hinge.max():.2f} |"
                f" {cfg.eta_reachability * hinge.max():.1f} | {int((hinge > 0).sum())} of {len(path)} |"
            )


if __name__ == "__main__":
    main()
