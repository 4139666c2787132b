"""Recipe: HRLfD-RbRS (and HRL-0 / HRAC / HRL-RS) on HRAC's Ant Gather (8 apples, 8 bombs in a 20×20 arena).

The same continuous agent as Ant Maze (:mod:`hrlfd.recipes.ant_common`) with Gather's settings from table 1.10: the
manager sees the 50-d state only (no desired goal), its reward is 1.0·Σ r_env (+1 apple, −1 bomb), and the
controller uses inner dones (bootstrapping stops at the end of each k-step segment). The metric is the mean return
of 5 evaluation episodes every 5000 frames (``eval_success`` is NaN: Gather has no success). HRLfD-RbRS needs
``demo=<path>`` (an hrlfd demo of ``hrlfd/AntGather-v0``).

Run: ``hrlfd train ant_gather algo=rbrs demo=antgather_demo.pt seed=0``.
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

RECIPE = "ant_gather"


@dataclass
class Config(AntConfig):
    """The Ant recipes' knobs (see :class:`hrlfd.recipes.ant_common.AntConfig`) with Ant Gather's defaults."""

    recipe: str = RECIPE
    man_rew_scale: float = 1.0
    inner_dones: bool = True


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
