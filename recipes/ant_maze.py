"""Recipe: HRLfD-RbRS (and HRL-0 / HRAC / HRL-RS) on HIRO's Ant Maze (U-shaped, 24×24).

HRAC's continuous agent (algorithm.md §1, table 1.10): TD3 manager with relative ±10 subgoals every k = 10
steps from (s, G), TD3 controller blind to x, y with ±30 actions, HIRO off-policy correction, adjacency network on
rounded (x, y) cells; manager reward 0.1·Σ r_env (r_env = −‖xy − G‖), no inner dones. Training goals are uniform
in [−4, 20]²; evaluation at G = (0, 16), success = distance < 5 (the episode stops there), 5 episodes every 5000
frames. HRLfD-RbRS adds the reachability hinge (η₁, m) and the controller's similarity shaping (λ), which need
``demo=<path>`` (an hrlfd demo of ``hrlfd/AntMaze-v0``; see :mod:`hrlfd.data.ant_demos`).

Run: ``hrlfd train ant_maze algo=rbrs demo=antmaze_demo.pt seed=0``.
"""

from __future__ import annotations

from dataclasses import dataclass

from hrlfd.recipes.ant_common import (
    AntConfig,
    AntTrainer,
    make_agent,
    make_env,
    make_losses,
    recipe_functions,
)

RECIPE = "ant_maze"


@dataclass
class Config(AntConfig):
    """The Ant recipes' knobs (see :class:`hrlfd.recipes.ant_common.AntConfig`) with Ant Maze's defaults."""

    recipe: str = RECIPE
    man_rew_scale: float = 0.1
    inner_dones: bool = False


train, load_agent, evaluate_run, rollout_run = recipe_functions(Config)


__all__ = [
    "RECIPE",
    "AntTrainer",
    "Config",
    "evaluate_run",
    "load_agent",
    "make_agent",
    "make_env",
    "make_losses",
    "rollout_run",
    "train",
]
