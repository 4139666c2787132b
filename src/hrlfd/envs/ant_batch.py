"""Batched Ant Maze / Ant Gather as TorchRL envs: N ants stepped closed-loop on MuJoCo's thread pool.

Both extend :class:`~hrlfd.envs.ant_batch_base.AntBatchEnvBase` (a :class:`torchrl.envs.EnvBase` with
``batch_size = [N]`` over one :class:`mujoco.batch.Batch`; see :mod:`hrlfd.envs.ant_batch_base` for the stepping,
the per-env auto-reset and the seeding), so env i of a batch seeded ``s`` replays the single gymnasium env
(:class:`~hrlfd.envs.ant_maze.AntMazeEnv`, :class:`~hrlfd.envs.ant_gather.AntGatherEnv`) seeded ``s + i``.

Keys (all with leading dim N): Ant Maze ``observation`` (30), ``achieved_goal`` (2), ``desired_goal`` (2),
``success`` (1, bool); Ant Gather ``observation`` (50); both ``reward`` (1), ``done``/``terminated``/``truncated`` (1).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Categorical, Composite, Unbounded

from hrlfd.envs.ant_batch_base import AntBatchEnvBase
from hrlfd.envs.ant_gather import (
    ANT_GATHER_CATCH_RANGE,
    ANT_GATHER_MAX_STEPS,
    ANT_GATHER_N_BINS,
    ANT_GATHER_SENSOR_RANGE,
    ANT_GATHER_TIME_SCALE,
)
from hrlfd.envs.ant_maze import (
    ANT_MAZE_EVAL_GOAL,
    ANT_MAZE_MAX_STEPS,
    ANT_MAZE_OBS_DIM,
    ANT_MAZE_SUCCESS_DISTANCE,
    ANT_MAZE_TIME_SCALE,
    sample_maze_goal,
)
from hrlfd.envs.ant_model import (
    ANT_QPOS_DIM,
    ANT_QVEL_DIM,
    GATHER_ACTIVITY_RANGE,
    MAZE_HEIGHT,
    MAZE_SIZE_SCALING,
    U_MAZE,
    gather_sensor_readings,
    gather_walls,
    maze_walls,
    sample_gather_objects,
    torso_yaw,
)

__all__ = ["AntBatchEnvBase", "AntGatherBatchEnv", "AntMazeBatchEnv"]


class AntMazeBatchEnv(AntBatchEnvBase):
    """N HIRO Ant Mazes (see :mod:`hrlfd.envs.ant_maze` for the task) as one TorchRL env, ``batch_size = [N]``.

    Args:
        num_envs: N.
        evaluate: every episode uses the evaluation goal (0, 16) (else goals ``U([−4, 20]²)``).
        goal: a fixed goal for every episode (overrides ``evaluate``).
        max_episode_steps: truncation horizon (500).
        terminate_on_success: terminate at the first step with distance < 5 (HRAC's evaluation).
        nthread: MuJoCo batch threads, the caller's included (0: all CPUs).
        dtype: dtype of observations, actions and rewards (float32; float64 reproduces the gymnasium env exactly).
        seed: env i draws from ``default_rng(seed + i)``.
    """

    def __init__(
        self,
        num_envs: int = 16,
        *,
        evaluate: bool = False,
        goal: Sequence[float] | None = None,
        max_episode_steps: int = ANT_MAZE_MAX_STEPS,
        terminate_on_success: bool = False,
        structure: Sequence[Sequence[int | str]] = U_MAZE,
        scaling: float = MAZE_SIZE_SCALING,
        height: float = MAZE_HEIGHT,
        nthread: int = 0,
        dtype: torch.dtype = torch.float32,
        device: torch.device | str | None = None,
        seed: int | None = None,
    ) -> None:
        self.evaluate = bool(evaluate)
        self.fixed_goal = None if goal is None else np.asarray(goal, dtype=np.float64).reshape(2)
        self.terminate_on_success = bool(terminate_on_success)
        super().__init__(
            maze_walls(structure, scaling, height),
            num_envs,
            ANT_MAZE_OBS_DIM,
            max_episode_steps,
            nthread,
            dtype,
            device,
            seed,
        )
        n, bs = self.num_envs, self.batch_size
        self._goal = np.tile(np.asarray(ANT_MAZE_EVAL_GOAL, dtype=np.float64), (n, 1))
        self.observation_spec = Composite(
            observation=Unbounded((*bs, ANT_MAZE_OBS_DIM), dtype=dtype, device=self.device),
            achieved_goal=Unbounded((*bs, 2), dtype=dtype, device=self.device),
            desired_goal=Unbounded((*bs, 2), dtype=dtype, device=self.device),
            success=Categorical(2, (*bs, 1), dtype=torch.bool, device=self.device),
            shape=bs,
            device=self.device,
        )

    @property
    def goal(self) -> np.ndarray:
        """The (N, 2) goals of the current episodes."""
        return self._goal

    def _task_state(self) -> dict:
        return {"goal": self._goal.copy()}

    def _load_task_state(self, state: dict) -> None:
        self._goal = np.array(state["goal"], dtype=np.float64, copy=True)

    def _observe(self) -> tuple[dict[str, torch.Tensor], np.ndarray]:
        self._write_ant_obs()
        self._obs[:, ANT_MAZE_OBS_DIM - 1] = self._t * ANT_MAZE_TIME_SCALE
        xy = self._obs[:, :2]
        diff = xy - self._goal
        dist = np.sqrt(np.sum(diff * diff, axis=-1))
        out = {
            "observation": self._tensor(self._obs),
            "achieved_goal": self._tensor(xy),
            "desired_goal": self._tensor(self._goal),
            "success": self._flag(dist < ANT_MAZE_SUCCESS_DISTANCE),
        }
        return out, dist

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        ids = self._reset_ids(tensordict)
        self._reset_ants(ids)
        for i in ids:
            if self.fixed_goal is not None:
                self._goal[i] = self.fixed_goal
            elif self.evaluate:
                self._goal[i] = ANT_MAZE_EVAL_GOAL
            else:
                self._goal[i] = sample_maze_goal(self._rngs[i])
        out, _ = self._observe()
        false = self._flag(np.zeros(self.num_envs, dtype=bool))
        return TensorDict(
            {**out, "done": false, "terminated": false.clone(), "truncated": false.clone()},
            batch_size=self.batch_size,
            device=self.device,
        )

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        self._simulate(tensordict)
        out, dist = self._observe()
        terminated = (dist < ANT_MAZE_SUCCESS_DISTANCE) & self.terminate_on_success
        truncated = self._t >= self.max_episode_steps
        return TensorDict(
            {
                **out,
                "reward": self._tensor(-dist).reshape(self.num_envs, 1),
                "done": self._flag(terminated | truncated),
                "terminated": self._flag(terminated),
                "truncated": self._flag(truncated),
            },
            batch_size=self.batch_size,
            device=self.device,
        )


class AntGatherBatchEnv(AntBatchEnvBase):
    """N HRAC Ant Gathers (see :mod:`hrlfd.envs.ant_gather` for the task) as one TorchRL env, ``batch_size = [N]``.

    Catching and sensing are vectorised over the N envs and their 16 objects: per env the objects are rows of
    ``objects_xy`` (N, K, 2), ``objects_is_apple`` and ``objects_alive`` (N, K); the torso position is the batch's
    ``xpos`` of the torso, as in the single env.

    Args:
        num_envs: N.
        n_apples, n_bombs, activity_range, catch_range, n_bins, sensor_range: as :class:`AntGatherEnv`.
        max_episode_steps: truncation horizon (500).
        nthread, dtype, device, seed: as :class:`AntMazeBatchEnv`.
    """

    _bind_xpos = True

    def __init__(
        self,
        num_envs: int = 16,
        *,
        n_apples: int = 8,
        n_bombs: int = 8,
        activity_range: float = GATHER_ACTIVITY_RANGE,
        catch_range: float = ANT_GATHER_CATCH_RANGE,
        n_bins: int = ANT_GATHER_N_BINS,
        sensor_range: float = ANT_GATHER_SENSOR_RANGE,
        max_episode_steps: int = ANT_GATHER_MAX_STEPS,
        nthread: int = 0,
        dtype: torch.dtype = torch.float32,
        device: torch.device | str | None = None,
        seed: int | None = None,
    ) -> None:
        self.n_apples, self.n_bombs = int(n_apples), int(n_bombs)
        self.activity_range, self.catch_range = float(activity_range), float(catch_range)
        self.n_bins, self.sensor_range, self.sensor_span = int(n_bins), float(sensor_range), 2 * math.pi
        obs_dim = ANT_QPOS_DIM + ANT_QVEL_DIM + 2 * self.n_bins + 1
        super().__init__(
            gather_walls(activity_range), num_envs, obs_dim, max_episode_steps, nthread, dtype, device, seed
        )
        n, k, bs = self.num_envs, self.n_apples + self.n_bombs, self.batch_size
        self.objects_xy = np.zeros((n, k, 2))
        self.objects_is_apple = np.zeros((n, k), dtype=bool)
        self.objects_alive = np.zeros((n, k), dtype=bool)
        self.observation_spec = Composite(
            observation=Unbounded((*bs, obs_dim), dtype=dtype, device=self.device),
            shape=bs,
            device=self.device,
        )

    @property
    def torso_xy(self) -> np.ndarray:
        """(N, 2) torso positions that catch and sense (``xpos`` of the torso, as the single env)."""
        return self._xpos[:, self.torso_id, :2]

    def _task_state(self) -> dict:
        return {
            "objects_xy": self.objects_xy.copy(),
            "objects_is_apple": self.objects_is_apple.copy(),
            "objects_alive": self.objects_alive.copy(),
        }

    def _load_task_state(self, state: dict) -> None:
        self.objects_xy = np.array(state["objects_xy"], dtype=np.float64, copy=True)
        self.objects_is_apple = np.array(state["objects_is_apple"], dtype=bool, copy=True)
        self.objects_alive = np.array(state["objects_alive"], dtype=bool, copy=True)

    def place_objects(self, env_id: int, xy: np.ndarray, is_apple: np.ndarray) -> None:
        """Replace env ``env_id``'s objects (``n_apples + n_bombs`` of them, all alive)."""
        self.objects_xy[env_id] = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        self.objects_is_apple[env_id] = np.asarray(is_apple, dtype=bool).reshape(-1)
        self.objects_alive[env_id] = True

    def _observe(self) -> dict[str, torch.Tensor]:
        self._write_ant_obs()
        apples, bombs = gather_sensor_readings(
            self.torso_xy,
            torso_yaw(self._qpos[:, 3:7]),
            self.objects_xy,
            self.objects_is_apple,
            self.objects_alive,
            self.n_bins,
            self.sensor_range,
            self.sensor_span,
        )
        k0 = ANT_QPOS_DIM + ANT_QVEL_DIM
        self._obs[:, k0 : k0 + self.n_bins] = apples
        self._obs[:, k0 + self.n_bins : k0 + 2 * self.n_bins] = bombs
        self._obs[:, -1] = self._t * ANT_GATHER_TIME_SCALE
        return {"observation": self._tensor(self._obs)}

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        ids = self._reset_ids(tensordict)
        for i in ids:  # objects first, then the ant's noise: the single env's order
            self.place_objects(
                i, *sample_gather_objects(self._rngs[i], self.n_apples, self.n_bombs, self.activity_range)
            )
        self._reset_ants(ids)
        false = self._flag(np.zeros(self.num_envs, dtype=bool))
        return TensorDict(
            {**self._observe(), "done": false, "terminated": false.clone(), "truncated": false.clone()},
            batch_size=self.batch_size,
            device=self.device,
        )

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        self._simulate(tensordict)
        delta = self.objects_xy - self.torso_xy[:, None, :]
        caught = self.objects_alive & (np.sum(delta * delta, axis=-1) < self.catch_range**2)
        reward = np.sum(caught & self.objects_is_apple, axis=-1) - np.sum(
            caught & ~self.objects_is_apple, axis=-1
        )
        self.objects_alive &= ~caught
        terminated = ~self.objects_alive.any(axis=-1)
        truncated = self._t >= self.max_episode_steps
        return TensorDict(
            {
                **self._observe(),
                "reward": self._tensor(reward.astype(np.float64)).reshape(self.num_envs, 1),
                "done": self._flag(terminated | truncated),
                "terminated": self._flag(terminated),
                "truncated": self._flag(truncated),
            },
            batch_size=self.batch_size,
            device=self.device,
        )
