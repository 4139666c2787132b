"""Gymnasium registration of the Ant tasks: ``hrlfd/AntMaze-v0`` and ``hrlfd/AntGather-v0``.

Extends gymnasium's registry (:func:`gymnasium.register`). The envs truncate their own episodes after 500 steps (the
time feature in the observation needs the step count anyway), so no ``TimeLimit`` wrapper is registered; kwargs
given to ``gymnasium.make`` reach the constructors (``evaluate=True``, ``goal=(x, y)``, ``max_episode_steps=…``).
"""

from __future__ import annotations

import gymnasium

# Literal ids and entry-point strings: registering imports neither MuJoCo nor dm_control.
ANT_MAZE_ENV_ID = "hrlfd/AntMaze-v0"
ANT_GATHER_ENV_ID = "hrlfd/AntGather-v0"
ANT_ENV_IDS: tuple[str, ...] = (ANT_MAZE_ENV_ID, ANT_GATHER_ENV_ID)
_ENTRY_POINTS = {
    ANT_MAZE_ENV_ID: "hrlfd.envs.ant_maze:AntMazeEnv",
    ANT_GATHER_ENV_ID: "hrlfd.envs.ant_gather:AntGatherEnv",
}


def register_ant_envs() -> tuple[str, ...]:
    """Register both Ant tasks with gymnasium unless already registered (idempotent); return their ids."""
    for env_id, entry_point in _ENTRY_POINTS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point=entry_point)
    return ANT_ENV_IDS
