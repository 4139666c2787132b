"""Recipe: HRLfD-RbRS (and HRL-0 / HRAC / HRL-RS) on Meta-World drawer-open (MT1, v3).

The continuous two-level agent on the hand's (x, y, z) (:mod:`hrlfd.recipes.metaworld_common`): relative ±5 cm
subgoals every k = 5 steps, TD3 on both levels, HIRO off-policy correction, adjacency network on 2 cm hand cells;
success rate over 50 held-out variations. ``protocol=paper`` (default: 500 episodes of 25 steps, evaluation episodes
of 50 steps) or ``protocol=standard`` (500-step episodes). HRL-RS / HRLfD-RbRS need ``demo=<path>``, e.g. from
``hrlfd demo make drawer_open quality=3`` (:mod:`hrlfd.data.metaworld_demos`).

Run: ``hrlfd train drawer_open algo=rbrs demo=drawer_open_q3.pt seed=0``.
"""

from __future__ import annotations

from dataclasses import dataclass

from hrlfd.recipes.ant_common import AntTrainer, make_agent, make_env, make_losses, recipe_functions
from hrlfd.recipes.metaworld_common import MetaWorldConfig

RECIPE = "drawer_open"


@dataclass
class Config(MetaWorldConfig):
    """The Meta-World recipes' knobs (:class:`hrlfd.recipes.metaworld_common.MetaWorldConfig`) for drawer-open."""

    recipe: str = RECIPE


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
