"""HIRO/HRAC Ant Maze as a :class:`gymnasium.Env` in the goal-env (``Dict`` observation) convention.

Extends :class:`hrlfd.envs.ant_model.AntArenaEnv` (a ``gymnasium.Env``) with HIRO's U-maze (``'Maze'``, size scaling
8, height 0.5: 8×8×4 blocks) and HRAC's goal wrapper ``EnvWithGoal`` (``envs/__init__.py``):

* observation ``s`` (30): ``qpos[:15] ++ qvel[:14] ++ [t·0.001]`` with ``t`` the steps taken in the episode;
  ``achieved_goal`` = φ(s) = ``qpos[:2]``, the torso (x, y); ``desired_goal`` = the episode's goal G;
* goal: training ``G ~ U([−4, 20]²)`` (it may lie inside a wall; HRAC does the same), evaluation ``G = (0, 16)``, the
  far end of the U; either can be overridden;
* reward ``r = −‖φ(s') − G‖₂`` every step; success ``‖φ(s') − G‖₂ < 5`` (HRAC: reward > −5);
* no termination (HRAC runs training episodes to the end; its evaluation stops at the first success, which
  ``terminate_on_success=True`` reproduces); truncation after 500 steps.

Random draws come from gymnasium's ``np_random`` (seeded by ``reset(seed=...)``), in the order ant qpos noise, qvel
noise, goal (:func:`hrlfd.envs.ant_batch.AntMazeBatchEnv` draws the same, so env i of a batch seeded ``s`` replays
``AntMazeEnv`` reset with ``seed = s + i``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium
import numpy as np

from hrlfd.envs.ant_model import (
    MAZE_HEIGHT,
    MAZE_SIZE_SCALING,
    U_MAZE,
    AntArenaEnv,
    maze_cell_center,
    maze_walls,
)

ANT_MAZE_ENV_ID = "hrlfd/AntMaze-v0"  # the same literal as hrlfd.envs.ant_registration
ANT_MAZE_OBS_DIM = 30
#: time feature scale: observation[29] = t · 0.001.
ANT_MAZE_TIME_SCALE = 0.001
#: training goals are uniform in this box (the maze's outer free area), evaluation uses the fixed goal.
ANT_MAZE_GOAL_LOW = (-4.0, -4.0)
ANT_MAZE_GOAL_HIGH = (20.0, 20.0)
ANT_MAZE_EVAL_GOAL = (0.0, 16.0)
ANT_MAZE_SUCCESS_DISTANCE = 5.0
ANT_MAZE_MAX_STEPS = 500


def sample_maze_goal(rng: np.random.Generator) -> np.ndarray:
    """A training goal ``U([−4, 20]²)`` (HRAC ``get_goal_sample_fn('AntMaze', evaluate=False)``)."""
    return rng.uniform(ANT_MAZE_GOAL_LOW, ANT_MAZE_GOAL_HIGH)


def goal_distance(achieved_goal: np.ndarray, desired_goal: np.ndarray) -> np.ndarray:
    """``‖achieved − desired‖₂`` over the last axis."""
    diff = np.asarray(achieved_goal, dtype=np.float64) - np.asarray(desired_goal, dtype=np.float64)
    return np.sqrt(np.sum(diff * diff, axis=-1))


class AntMazeEnv(AntArenaEnv):
    """HIRO's Ant Maze (U-maze, scaling 8), ant start (0, 0), goal-env observation.

    Args:
        evaluate: use the evaluation goal (0, 16) instead of uniform training goals (HRAC ``env.evaluate``).
        goal: a fixed goal for every episode (overrides ``evaluate``).
        max_episode_steps: truncation horizon (500).
        terminate_on_success: end the episode (``terminated``) at the first step with distance < 5, as HRAC's
            evaluation loop does; off for training.
        structure, scaling, height: the maze layout (HIRO ``'Maze'``, 8, 0.5 by default).
        render_mode: None or ``"rgb_array"`` (top-down view; needs an OpenGL backend, e.g. ``MUJOCO_GL=egl``).

    ``reset(options=...)`` accepts ``{"goal": (x, y)}`` and ``{"eval": bool}`` for that episode only.
    ``info`` carries ``success`` (bool) and ``dist`` (float64) as numpy scalars, which TorchRL's
    ``default_info_dict_reader`` can read.
    """

    def __init__(
        self,
        evaluate: bool = False,
        goal: Sequence[float] | None = None,
        max_episode_steps: int = ANT_MAZE_MAX_STEPS,
        terminate_on_success: bool = False,
        structure: Sequence[Sequence[int | str]] = U_MAZE,
        scaling: float = MAZE_SIZE_SCALING,
        height: float = MAZE_HEIGHT,
        render_mode: str | None = None,
    ) -> None:
        super().__init__(maze_walls(structure, scaling, height), render_mode=render_mode)
        self.structure = tuple(tuple(row) for row in structure)
        self.scaling = float(scaling)
        self.evaluate = bool(evaluate)
        self.fixed_goal = None if goal is None else np.asarray(goal, dtype=np.float64).reshape(2)
        self.max_episode_steps = int(max_episode_steps)
        self.terminate_on_success = bool(terminate_on_success)
        self.goal = np.asarray(ANT_MAZE_EVAL_GOAL, dtype=np.float64)
        box = gymnasium.spaces.Box(-np.inf, np.inf, (2,), np.float64)
        self.observation_space = gymnasium.spaces.Dict(
            observation=gymnasium.spaces.Box(-np.inf, np.inf, (ANT_MAZE_OBS_DIM,), np.float64),
            achieved_goal=box,
            desired_goal=box,
        )

    def free_cell_centers(self) -> list[tuple[float, float]]:
        """World (x, y) of every free cell's centre (the start cell included)."""
        return [
            maze_cell_center(i, j, self.structure, self.scaling)
            for i, row in enumerate(self.structure)
            for j, c in enumerate(row)
            if c in (0, "r")
        ]

    def _get_obs(self) -> dict[str, np.ndarray]:
        observation = np.concatenate([self.ant_observation(), [self.t * ANT_MAZE_TIME_SCALE]])
        return {
            "observation": observation,
            "achieved_goal": observation[:2].copy(),
            "desired_goal": self.goal.copy(),
        }

    def compute_reward(
        self, achieved_goal: np.ndarray, desired_goal: np.ndarray, info: dict[str, Any] | None = None
    ) -> np.ndarray:
        """``−‖achieved − desired‖₂`` (batched over leading dims), the goal-env hook for relabelling."""
        return -goal_distance(achieved_goal, desired_goal)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        super().reset(seed=seed)
        options = options or {}
        self.t = 0
        self._reset_ant()
        if options.get("goal") is not None:
            self.goal = np.asarray(options["goal"], dtype=np.float64).reshape(2)
        elif self.fixed_goal is not None:
            self.goal = self.fixed_goal.copy()
        elif options.get("eval", self.evaluate):
            self.goal = np.asarray(ANT_MAZE_EVAL_GOAL, dtype=np.float64)
        else:
            self.goal = sample_maze_goal(self.np_random)
        obs = self._get_obs()
        dist = goal_distance(obs["achieved_goal"], self.goal)
        return obs, {"success": np.asarray(dist < ANT_MAZE_SUCCESS_DISTANCE), "dist": np.asarray(dist)}

    def step(self, action: np.ndarray) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        self._simulate(action)
        self.t += 1
        obs = self._get_obs()
        dist = float(goal_distance(obs["achieved_goal"], self.goal))
        success = dist < ANT_MAZE_SUCCESS_DISTANCE
        terminated = bool(self.terminate_on_success and success)
        truncated = self.t >= self.max_episode_steps
        info = {"success": np.asarray(success), "dist": np.asarray(dist)}
        return obs, -dist, terminated, truncated, info
